"""Script arguments of the SFT warm-up (the SFTConfig and ModelConfig parts come from TRL)."""

from __future__ import annotations

from dataclasses import dataclass, field

from common.constants import DOMAINS, MODALITIES, TINY_FAMILIES, TINY_SIZES
from sft_warmup.demonstrations import DEFAULT_DEMO_STYLE, DEMO_STYLES

TASKS = ("tracking", "perception")


@dataclass
class ScriptArguments:
    domain: str = field(default="shell", metadata={"help": "chess or shell"})
    task: str = field(default="tracking", metadata={
        "help": "tracking (benchmark prompts answered with step-by-step demonstrations) or perception (the "
                "benchmark's one-image question answered with the action's text: a warm-up that teaches reading "
                "action images)"})
    modality: str = field(default="text", metadata={"help": "text, image or mixed actions in the prompts"})
    image_fraction: float | None = field(default=None, metadata={"help": "share of image actions (mixed only)"})
    num_actions: int = field(default=10, metadata={"help": "actions per demonstration (rows are truncated)"})
    num_demonstrations: int = field(default=1000, metadata={"help": "unique training prefixes to demonstrate"})
    # One default for every modality: writing each action out before its new state is the same habit on text
    # and on images, which is what lets text-trained tracking carry over to image actions.
    demo_style: str = field(default=DEFAULT_DEMO_STYLE, metadata={"help": "track, transcribe-then-track or final-only"})
    dataset_path: str | None = field(default=None, metadata={"help": "folder of a dataset made by python -m data_gen"})
    official: bool = field(default=False, metadata={"help": "use the official MET-Bench train split instead"})
    image_size: int | None = field(default=None, metadata={"help": "resize action images to this many pixels"})
    generate_data_if_missing: bool = field(
        default=False, metadata={"help": "generate a dataset at dataset_path when the folder does not exist"})
    generate_train_rows: int | None = field(
        default=None, metadata={"help": "train rows to generate (default: 10% more than num_demonstrations)"})
    generate_eval_rows: int = field(default=50, metadata={"help": "validation and test rows to generate"})
    generate_seed: int = field(default=0, metadata={"help": "seed of the generated dataset"})
    tiny_model_family: str = field(
        default="gemma3", metadata={"help": "family of the tiny model built when model_name_or_path is not set"})
    tiny_model_size: str = field(default="test", metadata={"help": "test or demo"})
    tiny_model_dir: str | None = field(
        default=None, metadata={"help": "where the tiny model is built (default runs/tiny_models/FAMILY_SIZE)"})
    min_num_actions: int | None = field(
        default=None, metadata={"help": "length curriculum: each demonstration is cut to a length drawn from "
                                        "min_num_actions..num_actions (seeded by example_id); unset: all full length"})
    stop_at_accuracy: float | None = field(
        default=None, metadata={"help": "stop the warm-up once greedy validation accuracy reaches this (unset: never)"})
    stop_check_every: int = field(default=20, metadata={"help": "steps between stop_at_accuracy checks"})
    stop_check_examples: int = field(default=100, metadata={"help": "validation examples decoded per check"})
    stop_check_max_new_tokens: int = field(default=256, metadata={"help": "generation budget per check example"})

    def validate(self) -> None:
        """Raise ValueError with one line saying what is wrong."""
        if self.domain not in DOMAINS:
            raise ValueError(f"domain must be one of {', '.join(DOMAINS)}, got {self.domain!r}")
        if self.task not in TASKS:
            raise ValueError(f"task must be one of {', '.join(TASKS)}, got {self.task!r}")
        if self.modality not in MODALITIES:
            raise ValueError(f"modality must be one of {', '.join(MODALITIES)}, got {self.modality!r}")
        if self.modality == "mixed" and (self.image_fraction is None or not 0.0 <= self.image_fraction <= 1.0):
            raise ValueError(f"modality mixed needs image_fraction in [0, 1], got {self.image_fraction!r}")
        if self.demo_style not in DEMO_STYLES:
            raise ValueError(f"demo_style must be one of {', '.join(DEMO_STYLES)}, got {self.demo_style!r}")
        if self.num_actions < 0 or self.num_demonstrations < 1:
            raise ValueError("num_actions must be >= 0 and num_demonstrations >= 1")
        if self.official == (self.dataset_path is not None):
            raise ValueError("give exactly one of dataset_path (a generated dataset) or official: true")
        if self.official and self.generate_data_if_missing:
            raise ValueError("generate_data_if_missing needs dataset_path, not the official data")
        if self.min_num_actions is not None and not 1 <= self.min_num_actions <= self.num_actions:
            raise ValueError(f"min_num_actions must be in 1..num_actions ({self.num_actions}), got {self.min_num_actions}")
        if self.stop_at_accuracy is not None and not 0.0 < self.stop_at_accuracy <= 1.0:
            raise ValueError(f"stop_at_accuracy must be in (0, 1], got {self.stop_at_accuracy}")
        if self.stop_check_every < 1 or self.stop_check_examples < 1:
            raise ValueError("stop_check_every and stop_check_examples must be >= 1")
        if self.tiny_model_family not in TINY_FAMILIES:
            raise ValueError(f"tiny_model_family must be one of {', '.join(TINY_FAMILIES)}")
        if self.tiny_model_size not in TINY_SIZES:
            raise ValueError(f"tiny_model_size must be one of {', '.join(TINY_SIZES)}")

    @property
    def train_rows_to_generate(self) -> int:
        if self.generate_train_rows is not None:
            return self.generate_train_rows
        return self.num_demonstrations + self.num_demonstrations // 10 + 10
