"""Which parameters a training stage updates: all of them, or only the vision side of a VLM.

Training only the vision side (the vision tower and the projector into the language model) changes what image
tokens mean to the language model and nothing else: a prompt without images goes through none of those weights,
so text-prompt behaviour stays exactly as it was.
"""

from __future__ import annotations

from models.loading import VISION_MODULES

TRAINABLE = ("all", "vision")


def is_vision_parameter(name: str) -> bool:
    return any(part in VISION_MODULES for part in name.split("."))


def set_trainable(model, which: str) -> int:
    """Freeze every parameter outside `which`; returns how many parameters stay trainable."""
    if which not in TRAINABLE:
        raise ValueError(f"trainable must be one of {', '.join(TRAINABLE)}, got {which!r}")
    count = 0
    for name, parameter in model.named_parameters():
        if which == "vision":
            parameter.requires_grad_(is_vision_parameter(name))
        count += parameter.numel() if parameter.requires_grad else 0
    if count == 0:
        raise ValueError(f"the model has no {which} parameters to train (looked for {', '.join(VISION_MODULES)})")
    return count
