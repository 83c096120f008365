"""Generation backends behind one call: generate(prompts, max_new_tokens=..., on_batch=..., progress=...).

A backend returns one text (or the exception of a failed request) per prompt, and calls
`on_batch(indices, texts, truncated)` as results come in; `truncated` says per text whether the token limit cut
it (None where the backend cannot tell).
"""

from __future__ import annotations

from inference.generate import generate_responses


class HFBackend:
    """A local Hugging Face model; raises on failure (the responses saved so far stay on disk)."""

    def __init__(self, model, processor, batch_size: int = 16):
        self.model = model
        self.processor = processor
        self.batch_size = batch_size
        self.chunk_size = batch_size * 4  # examples whose prompts (and images) are held in memory at once

    def generate(self, prompts, *, max_new_tokens, on_batch=None, progress=True):
        """Texts in input order; `on_batch(indices, texts, truncated)` gets, per text, whether the token limit
        cut it (generation reached max_new_tokens without an end-of-sequence token)."""
        truncated = [None] * len(prompts)

        def forward(indices, texts):
            on_batch(indices, texts, [truncated[i] for i in indices])

        return generate_responses(
            self.model,
            self.processor,
            prompts,
            max_new_tokens=max_new_tokens,
            batch_size=self.batch_size,
            progress=progress,
            on_batch=None if on_batch is None else forward,
            truncated=truncated,
        )


def build_backend(config: dict):
    if config["backend"] == "openai":
        from evaluation.openai_backend import OpenAIBackend

        backend = OpenAIBackend(
            config["base_url"],
            config["model"],
            api_key_env=config["api_key_env"],
            concurrency=config["concurrency"],
            seed=config.get("request_seed", 0),
        )
        backend.chunk_size = max(32, config["concurrency"] * 4)
        return backend
    from models.loading import load_model_and_processor

    import torch

    model, processor = load_model_and_processor(config["model"], dtype=config.get("dtype") or "auto",
                                                revision=config.get("revision"),
                                                trust_remote_code=config.get("trust_remote_code", False))
    if torch.cuda.is_available() and model.device.type == "cpu":
        model.to("cuda")
    return HFBackend(model, processor, batch_size=config["batch_size"])
