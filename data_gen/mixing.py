"""Which trajectories of a mixed-modality training set are shown as images.

The benchmark's mixed setting draws each action independently (`data_gen.prompts.image_mask`). Training can also
mix per trajectory: a trajectory is shown entirely as images with probability `image_fraction`, else entirely as
text, drawn from a hash of its example id, so every process and every run makes the same draw.
"""

from __future__ import annotations

import hashlib

MIX_UNITS = ("action", "trajectory")


def trajectory_shows_images(example_id: str, image_fraction: float) -> bool:
    if not 0.0 <= float(image_fraction) <= 1.0:
        raise ValueError(f"image_fraction must lie in [0, 1], got {image_fraction!r}")
    digest = hashlib.sha256(f"trajectory\x00{example_id}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2**64 < float(image_fraction)


def row_modality(example_id: str, modality: str, image_fraction: float | None,
                 mix_per: str = "action") -> tuple[str, float | None]:
    """The (modality, image_fraction) that one row's prompt is built with under `mix_per`."""
    if mix_per not in MIX_UNITS:
        raise ValueError(f"mix_per must be one of {', '.join(MIX_UNITS)}, got {mix_per!r}")
    if modality != "mixed" or mix_per == "action":
        return modality, image_fraction
    if image_fraction is None:
        raise ValueError("mixed modality needs an image_fraction")
    return ("image" if trajectory_shows_images(str(example_id), image_fraction) else "text"), None
