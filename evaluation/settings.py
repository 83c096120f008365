"""The benchmark settings a run covers, their summary keys, and the evaluator's run defaults."""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass

from common.constants import DOMAINS, MODALITIES

DEFAULT_MIXED_FRACTION = 0.5
FEW_SHOT_COUNT = 5
PERCEPTION_MAX_NEW_TOKENS = 24
# The MET-Bench evaluator's defaults, and so `python -m evaluation run`'s: zero-shot prompts, 4,096 new tokens.
# Training and its checks (SFT warm-up, its early stop, the GRPO callback, the demo) pass their own style
# (chain-of-thought) and lengths explicitly.
DEFAULT_STYLES = ("zero-shot",)
DEFAULT_MAX_NEW_TOKENS = 4096


@dataclass(frozen=True)
class Setting:
    domain: str
    modality: str
    style: str
    num_actions: int
    image_fraction: float | None = None  # only for "mixed"
    max_new_tokens: int | None = None  # the generation budget it runs with (recorded in config.json)

    @property
    def uses_images(self) -> bool:
        return self.modality in ("image", "mixed")

    @property
    def cascaded(self) -> bool:
        return self.style == "cascaded" and self.uses_images

    def base_key(self) -> str:
        modality = self.modality
        if modality == "mixed":
            modality = f"mixed{self.image_fraction:g}"
        return f"{self.domain}-{modality}"

    def to_dict(self) -> dict:
        return asdict(self)


def setting_key(setting: Setting, *, several_lengths: bool, several_styles: bool) -> str:
    """`shell-text`, `shell-mixed0.5`, `shell-text@20` (several lengths), `chess-image:cascaded` (several styles)."""
    key = setting.base_key()
    if several_lengths:
        key += f"@{setting.num_actions}"
    if several_styles:
        key += f":{setting.style}"
    return key


def file_stem(key: str) -> str:
    return key.replace(":", "_").replace("@", "_L")


def expand_settings(domains, modalities, image_fractions, styles, lengths,
                    max_new_tokens: int | None = None) -> dict[str, Setting]:
    """All combinations, keyed by summary key. Cascaded tracking of text actions is the chain-of-thought
    text setting, so it is kept only when cascaded is the sole style."""
    fractions = list(image_fractions) or [DEFAULT_MIXED_FRACTION]
    several_lengths = len(lengths) > 1
    several_styles = len(styles) > 1
    settings: dict[str, Setting] = {}
    for domain, style, modality, length in itertools.product(domains, styles, modalities, lengths):
        if style == "cascaded" and modality == "text" and several_styles:
            continue
        if style == "fen-trace" and domain != "chess":  # the board trace exists only for chess
            continue
        for fraction in fractions if modality == "mixed" else [None]:
            setting = Setting(domain, modality, style, int(length), fraction, max_new_tokens)
            key = setting_key(setting, several_lengths=several_lengths, several_styles=several_styles)
            settings[key] = setting
    return settings

