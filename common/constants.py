"""Names shared by every layer: the benchmark's domains and modalities, the tiny model families and sizes."""

from rewards.scoring import DOMAINS  # the domains the scorer knows; rewards imports no other project package

MODALITIES = ("text", "image", "mixed")
TINY_FAMILIES = ("gemma3", "qwen2_5_vl", "qwen3_vl", "smolvlm")
TINY_SIZES = ("test", "demo", "demo-narrow")

__all__ = ["DOMAINS", "MODALITIES", "TINY_FAMILIES", "TINY_SIZES", "TRAINABLE"]

# What a training stage updates: every weight, the vision tower and projector only, or everything else.
TRAINABLE = ("all", "vision", "language")
