"""Resuming from the last complete checkpoint.

transformers writes a checkpoint folder in place and `trainer_state.json` last, so a folder without it is
what a kill during saving leaves behind. Such folders are never resumed from and are removed at start-up.
"""

from __future__ import annotations

import os
import re
import shutil

from transformers.trainer_utils import PREFIX_CHECKPOINT_DIR

from training.args import ConfigError

_CHECKPOINT = re.compile(rf"^{PREFIX_CHECKPOINT_DIR}-(\d+)$")
STATE_FILE = "trainer_state.json"


def checkpoints(output_dir: str) -> list[tuple[int, str, bool]]:
    """(step, path, complete) of every checkpoint folder, oldest first."""
    if not os.path.isdir(output_dir):
        return []
    found = []
    for name in os.listdir(output_dir):
        match = _CHECKPOINT.match(name)
        path = os.path.join(output_dir, name)
        if match and os.path.isdir(path):
            found.append((int(match.group(1)), path, os.path.isfile(os.path.join(path, STATE_FILE))))
    return sorted(found)


def remove_incomplete_checkpoints(output_dir: str) -> list[str]:
    removed = []
    for _, path, complete in checkpoints(output_dir):
        if not complete:
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def resolve_resume(value, output_dir: str) -> str | None:
    """`resume_from_checkpoint` as given (None, "true"/"false", or a path) -> a complete checkpoint path or None."""
    if value is None or (isinstance(value, str) and value.lower() in ("false", "none", "")) or value is False:
        return None
    if value is True or (isinstance(value, str) and value.lower() == "true"):
        complete = [path for _, path, ok in checkpoints(output_dir) if ok]
        return complete[-1] if complete else None
    if not os.path.isfile(os.path.join(value, STATE_FILE)):
        raise ConfigError("resume_from_checkpoint", f"{value} is not a complete checkpoint (no {STATE_FILE})")
    return value


def load_resumed_weights(trainer, checkpoint: str | None) -> bool:
    """Load a full-model checkpoint's weights into the trainer's model before `trainer.train(resume_from_checkpoint)`.

    transformers 5 writes a checkpoint's weights under the names the model has on the hub and its Trainer reads
    them back, not strictly, under the model's own names: for Gemma 3 and the other VLMs whose names differ it loads
    nothing and trains on from the starting weights (huggingface/transformers#40187). `from_pretrained` maps the
    names, so the weights are loaded through it here; the Trainer still restores the optimizer, scheduler, RNG
    and step. Adapters (LoRA), DeepSpeed and FSDP checkpoints load through their own paths. True when loaded.
    """
    from transformers.utils import SAFE_WEIGHTS_INDEX_NAME, SAFE_WEIGHTS_NAME

    if checkpoint is None or trainer.is_deepspeed_enabled or trainer.is_fsdp_enabled:
        return False
    model = trainer.accelerator.unwrap_model(trainer.model)
    if hasattr(model, "peft_config") or not any(
            os.path.isfile(os.path.join(checkpoint, name)) for name in (SAFE_WEIGHTS_NAME, SAFE_WEIGHTS_INDEX_NAME)):
        return False
    saved = type(model).from_pretrained(checkpoint, dtype=model.dtype)
    model.load_state_dict(saved.state_dict(), strict=True)
    del saved
    return True
