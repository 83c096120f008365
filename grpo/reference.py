"""How GRPOTrainer loads the reference policy of the KL term (beta > 0, full fine-tuning).

TRL reloads the reference from the policy's folder with `model_init_kwargs`, defaulting to the policy's dtype and
top-level attention. With fp32 master weights that would be a second float32 copy of the model (17 GB for Gemma 3
4B); the reference is never trained and, under `bf16: true`, computes in bfloat16 anyway, so it is loaded in
bfloat16 (8.6 GB, the checkpoint's own values). Its attention is the policy's, tower by tower.
"""

from __future__ import annotations

import contextlib
import logging

import torch

# TRL warns that model_init_kwargs are ignored when the policy is passed as a model; they are still what it
# builds the reference with, which is what they are set for here.
_IGNORED_WARNING = "model_init_kwargs` to the `GRPOConfig`, but your model is already instantiated"


def reference_model_kwargs(policy, model_args, training_args) -> dict | None:
    """model_init_kwargs for the reference model, or None when TRL builds none (beta 0, LoRA) or the user set them."""
    from models.loading import attention_per_tower

    if training_args.beta == 0.0 or model_args.use_peft or training_args.model_init_kwargs is not None:
        return None
    dtype = policy.dtype
    if dtype == torch.float32 and (training_args.bf16 or training_args.fp16):
        dtype = torch.bfloat16 if training_args.bf16 else torch.float16
    kwargs = {"dtype": str(dtype).removeprefix("torch.")}
    attention = attention_per_tower(policy.config, model_args.attn_implementation)
    if attention is not None:
        kwargs["attn_implementation"] = attention
    if model_args.model_revision not in (None, "main"):
        kwargs["revision"] = model_args.model_revision
    return kwargs


class _DropIgnoredWarning(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return _IGNORED_WARNING not in record.getMessage()


@contextlib.contextmanager
def reference_kwargs_warning_silenced():
    """Around GRPOTrainer(...): drop TRL's (here untrue) warning that model_init_kwargs are ignored."""
    trl_logger = logging.getLogger("trl.trainer.grpo_trainer")
    dropper = _DropIgnoredWarning()
    trl_logger.addFilter(dropper)
    try:
        yield
    finally:
        trl_logger.removeFilter(dropper)
