"""Greedy batched generation with a local Hugging Face VLM (the evaluation backend and the training-time checks)."""

from __future__ import annotations

import copy
from collections.abc import Callable

import torch
from tqdm.auto import tqdm


def _prompt_text(processor, prompt: dict) -> str:
    return processor.apply_chat_template(prompt["prompt"], add_generation_prompt=True, tokenize=False)


def _tokenizer(processor):
    return getattr(processor, "tokenizer", processor)


def _greedy_config(model, max_new_tokens: int, tokenizer):
    config = copy.deepcopy(model.generation_config)
    config.do_sample = False
    # Sampling knobs from the checkpoint's generation_config would only produce warnings under greedy decoding.
    config.temperature = None
    config.top_p = None
    config.top_k = None
    config.max_new_tokens = max_new_tokens
    config.max_length = None
    config.use_cache = True
    if config.pad_token_id is None:
        config.pad_token_id = tokenizer.pad_token_id if tokenizer.pad_token_id is not None else tokenizer.eos_token_id
    return config


def hit_token_limit(new_tokens: torch.Tensor, generation_config, max_new_tokens: int) -> list[bool]:
    """Per row of generated tokens: True when it reached max_new_tokens and holds no end-of-sequence token."""
    stop = generation_config.eos_token_id
    stop = [] if stop is None else [stop] if isinstance(stop, int) else list(stop)
    if new_tokens.shape[1] < max_new_tokens:  # every row stopped before the limit
        return [False] * new_tokens.shape[0]
    if not stop:
        return [True] * new_tokens.shape[0]
    stopped = torch.isin(new_tokens, torch.tensor(stop, device=new_tokens.device)).any(dim=1)
    return [not bool(flag) for flag in stopped]


def _batches(texts: list[str], prompts: list[dict], tokenizer, batch_size: int) -> list[list[int]]:
    """Indices grouped by whether they carry images, sorted by length, cut into batches."""
    lengths = [len(ids) for ids in tokenizer(texts, add_special_tokens=False)["input_ids"]]
    batches = []
    for has_images in (False, True):
        group = [i for i, p in enumerate(prompts) if bool(p.get("images")) == has_images]
        group.sort(key=lambda i: (len(prompts[i].get("images") or []), lengths[i]))
        batches += [group[start : start + batch_size] for start in range(0, len(group), batch_size)]
    return batches


def generate_responses(
    model,
    processor,
    prompts: list[dict],
    *,
    max_new_tokens: int,
    batch_size: int = 16,
    progress: bool = True,
    on_batch: Callable[[list[int], list[str]], None] | None = None,
    truncated: list | None = None,
) -> list[str]:
    """Greedy completions for `prompts` ({"prompt": messages, "images": [...]}) in input order.

    Batches hold prompts of similar length (left padded, KV cache). `on_batch(indices, texts)` is called as
    each batch finishes, so callers can save results before the next batch starts. A `truncated` list (one entry
    per prompt) is filled, batch by batch before on_batch, with True where the completion hit max_new_tokens
    without an end-of-sequence token: the response was cut by the token limit.
    """
    if batch_size < 1:
        raise ValueError("batch_size must be at least 1")
    if not prompts:
        return []
    tokenizer = _tokenizer(processor)
    texts = [_prompt_text(processor, prompt) for prompt in prompts]
    batches = _batches(texts, prompts, tokenizer, batch_size)
    generation_config = _greedy_config(model, max_new_tokens, tokenizer)
    results: list[str | None] = [None] * len(prompts)

    was_training = model.training
    padding_side = tokenizer.padding_side
    tokenizer.padding_side = "left"
    model.eval()
    bar = tqdm(total=len(prompts), desc="generating", unit="ex", disable=not progress)
    try:
        with torch.no_grad():
            for indices in batches:
                batch_texts = [texts[i] for i in indices]
                kwargs = {"text": batch_texts, "padding": True, "return_tensors": "pt"}
                if prompts[indices[0]].get("images"):
                    kwargs["images"] = [list(prompts[i]["images"]) for i in indices]
                inputs = processor(**kwargs).to(model.device)
                if "pixel_values" in inputs:
                    inputs["pixel_values"] = inputs["pixel_values"].to(model.dtype)
                output = model.generate(**inputs, generation_config=generation_config)
                new_tokens = output[:, inputs["input_ids"].shape[1] :]
                decoded = tokenizer.batch_decode(new_tokens, skip_special_tokens=True)
                if truncated is not None:
                    for i, cut in zip(indices, hit_token_limit(new_tokens, generation_config, max_new_tokens)):
                        truncated[i] = cut
                for i, text in zip(indices, decoded):
                    results[i] = text
                if on_batch is not None:
                    on_batch(list(indices), list(decoded))
                bar.update(len(indices))
    finally:
        bar.close()
        tokenizer.padding_side = padding_side
        if was_training:
            model.train()
    return results  # type: ignore[return-value]
