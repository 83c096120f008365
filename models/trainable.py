"""Which parameters a training stage updates: all of them, only the vision side of a VLM, or only its language side.

Training only the vision side (the vision tower and the projector into the language model) changes what image
tokens mean to the language model and nothing else: a prompt without images goes through none of those weights,
so text-prompt behaviour stays exactly as it was. Training only the language side keeps what a perception
warm-up taught the vision tower: a tracking warm-up at a text model's learning rate would otherwise overwrite it.
"""

from __future__ import annotations

from common.constants import TRAINABLE
from models.loading import VISION_MODULES


def is_vision_parameter(name: str) -> bool:
    return any(part in VISION_MODULES for part in name.split("."))


def set_trainable(model, which: str) -> int:
    """Freeze every parameter outside `which`; returns how many parameters stay trainable."""
    if which not in TRAINABLE:
        raise ValueError(f"trainable must be one of {', '.join(TRAINABLE)}, got {which!r}")
    count = 0
    for name, parameter in model.named_parameters():
        if which != "all":
            parameter.requires_grad_(is_vision_parameter(name) == (which == "vision"))
        count += parameter.numel() if parameter.requires_grad else 0
    if count == 0:
        raise ValueError(f"the model has no {which} parameters to train (vision: {', '.join(VISION_MODULES)})")
    return count
