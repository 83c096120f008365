"""Greedy decoding of a fixed validation subset and its benchmark score, for the checks made during training.

The SFT warm-up's stop check and the GRPO cross-modal callback both score greedy answers with `score_responses`.
`decode_and_score` is the model-side part (any model, any process); `decode_during_training` runs it inside a
trainer, on the main process only, or on every process when the weights are sharded (ZeRO-3, FSDP), since then
all of them must take part in each forward pass.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from inference.generate import generate_responses


def score_responses(domain: str, responses: Sequence[str], targets: Sequence[tuple]) -> dict:
    """rewards.aggregate of the responses against their (final_state, initial_state) targets."""
    from rewards.scoring import aggregate, score_example

    if len(responses) != len(targets):
        raise ValueError(f"{len(responses)} responses for {len(targets)} targets")
    per_example = [score_example(domain, text, final, initial_state=initial)
                   for text, (final, initial) in zip(responses, targets)]
    return aggregate(domain, per_example)


def decode_and_score(model, processor, domain: str, prompts: Sequence[dict] | Callable[[int], dict],
                     targets: Sequence[tuple], *, max_new_tokens: int, batch_size: int,
                     chunk_size: int | None = None) -> dict:
    """Greedy answers to `prompts` scored against `targets` ((final_state, initial_state) per example).

    `prompts` is a list, or `prompt_for(i)` building the i-th prompt: built `chunk_size` at a time (default: four
    batches), so only a few batches of rendered images are alive at once.
    """
    prompt_for = prompts.__getitem__ if isinstance(prompts, Sequence) else prompts
    chunk = chunk_size or batch_size * 4
    responses: list[str] = []
    for start in range(0, len(targets), chunk):
        built = [prompt_for(i) for i in range(start, min(start + chunk, len(targets)))]
        responses += generate_responses(model, processor, built, max_new_tokens=max_new_tokens,
                                        batch_size=batch_size, progress=False)
    return score_responses(domain, responses, targets)


def is_sharded(accelerator) -> bool:
    """ZeRO-3 and FSDP shard the weights: every process must take part in decoding."""
    plugin = getattr(accelerator.state, "deepspeed_plugin", None)
    if plugin is not None and plugin.zero_stage == 3:
        return True
    return getattr(accelerator, "is_fsdp2", False) or accelerator.distributed_type.name == "FSDP"


def decode_during_training(trainer, measure: Callable):
    """`measure(model)` with the trainer's model unwrapped for generation; its result on the main process, None
    on the others. Call it on every process: with sharded weights all of them decode, and all of them wait for
    the main process at the end."""
    from trl.models.utils import unwrap_model_for_generation

    accelerator = trainer.accelerator
    result = None
    if accelerator.is_main_process or is_sharded(accelerator):
        with unwrap_model_for_generation(
            trainer.model_wrapped, accelerator,
            gradient_checkpointing_kwargs=trainer.args.gradient_checkpointing_kwargs,
        ) as model:
            result = measure(model)
    accelerator.wait_for_everyone()
    return result if accelerator.is_main_process else None
