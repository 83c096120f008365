"""Script arguments of the SFT warm-up (the SFTConfig and ModelConfig parts come from TRL)."""

from __future__ import annotations

from dataclasses import dataclass, field

from common.cli import UsageError
from common.constants import DOMAINS, MODALITIES, TRAINABLE
from data_gen.mixing import MIX_UNITS
from sft_warmup.demonstrations import DEFAULT_DEMO_STYLE, DEMO_STYLES
from training.args import TrainingScriptArguments

TASKS = ("tracking", "perception")
TARGETS = ("demonstrations", "self_text")
STOP_METRICS = ("accuracy", "changed_square_accuracy")


@dataclass
class ScriptArguments(TrainingScriptArguments):
    domain: str = field(default="shell", metadata={"help": "chess or shell"})
    task: str = field(default="tracking", metadata={
        "help": "tracking (benchmark prompts answered with step-by-step demonstrations) or perception (the "
                "benchmark's one-image question answered with the action's text: a warm-up that teaches reading "
                "action images)"})
    modality: str = field(default="text", metadata={"help": "text, image or mixed actions in the prompts"})
    image_fraction: float | None = field(default=None, metadata={"help": "share of image actions (mixed only)"})
    mix_per: str = field(default="action", metadata={
        "help": "with modality mixed: action (each action an image with probability image_fraction) or trajectory "
                "(each trajectory all images with probability image_fraction, else all text)"})
    modality_batches: bool = field(default=False, metadata={
        "help": "with mix_per trajectory: each batch all text or all image trajectories, the two kinds of batch "
                "spread evenly through training, so that text trajectories are not padded to image length "
                "(sft_warmup.modality_batches; needs max_steps, not with a length-grouped sampler)"})
    text_first_batches: int = field(default=0, metadata={
        "help": "with modality_batches: this many optimizer steps of text batches before the two modalities take "
                "turns"})
    targets: str = field(default="demonstrations", metadata={
        "help": "demonstrations (synthetic step-by-step answers) or self_text (cross-modal self-distillation: the "
                "starting model's own greedy answers to the text prompts of the same trajectories, kept where "
                "correct, learned on prompts in `modality`, image or mixed)"})
    self_text_max_new_tokens: int = field(default=256, metadata={"help": "decoding budget of the self_text answers"})
    self_text_batch_size: int = field(default=32, metadata={"help": "decoding batch size of the self_text answers"})
    trainable: str = field(default="all", metadata={
        "help": "all; vision: train only the vision tower and projector (prompts without images then behave "
                "exactly as before); language: everything else (keeps what a perception warm-up taught the vision "
                "tower). Full weights, not with use_peft"})
    perception_uniform_fraction: float = field(default=0.0, metadata={
        "help": "perception task: the share of its demonstrations that are actions drawn uniformly (chess: a move "
                "between any two squares) instead of the training split's, whose natural frequencies let a model "
                "guess the to-square from the from-square"})
    num_actions: int = field(default=10, metadata={"help": "actions per demonstration (rows are truncated)"})
    num_demonstrations: int = field(default=1000, metadata={"help": "unique training prefixes to demonstrate"})
    # One default for every modality: writing each action out before its new state is the same habit on text
    # and on images, which is what lets text-trained tracking carry over to image actions.
    demo_style: str = field(default=DEFAULT_DEMO_STYLE, metadata={"help": ", ".join(DEMO_STYLES)})
    dataset_path: str | None = field(default=None, metadata={"help": "folder of a dataset made by python -m data_gen"})
    official: bool = field(default=False, metadata={"help": "use the official MET-Bench train split instead"})
    image_size: int | None = field(default=None, metadata={"help": "resize action images to this many pixels"})
    min_num_actions: int | None = field(
        default=None, metadata={"help": "length curriculum: each demonstration is cut to a length drawn from "
                                        "min_num_actions..num_actions (seeded by example_id); unset: all full length"})
    stop_at_accuracy: float | None = field(
        default=None, metadata={"help": "stop the warm-up once greedy validation accuracy reaches this (unset: never)"})
    stop_metric: str = field(
        default="accuracy", metadata={"help": "what stop_at_accuracy applies to: accuracy, or for chess also "
                                              "changed_square_accuracy (the squares the moves changed)"})
    stop_check_every: int = field(default=20, metadata={"help": "steps between stop_at_accuracy checks"})
    stop_check_from: int = field(default=0, metadata={
        "help": "no stop_at_accuracy check before this step (checks stay on multiples of stop_check_every): a "
                "warm-up that cannot have learned yet spends no time decoding"})
    stop_check_examples: int = field(default=100, metadata={"help": "validation examples decoded per check"})
    stop_check_balanced: bool = field(default=False, metadata={
        "help": "draw a tracking check's examples in turn from each opening (initial state and first action) of "
                "the validation split instead of its first rows"})
    stop_after_checks: int = field(default=1, metadata={
        "help": "consecutive checks at or above stop_at_accuracy before the warm-up stops (a perception warm-up "
                "that stops at the first perfect check may only just tell its images apart)"})
    stop_check_max_new_tokens: int = field(default=256, metadata={"help": "generation budget per check example"})
    stop_check_modality: str | None = field(default=None, metadata={
        "help": "text or image: the actions of the tracking checks' prompts (unset: as the warm-up's, mixed "
                "included); a mixed warm-up that should stop once it tracks image actions checks image"})
    stop_check_dense_from: float | None = field(default=None, metadata={
        "help": "once a check reaches this (below stop_at_accuracy), check every stop_check_dense_every steps "
                "until one falls below it again (unset: always every stop_check_every)"})
    stop_check_dense_every: int = field(default=1, metadata={"help": "steps between checks at or above "
                                                                     "stop_check_dense_from"})

    def validate(self) -> None:
        """Raise UsageError with one line saying what is wrong."""
        if self.domain not in DOMAINS:
            raise UsageError(f"domain must be one of {', '.join(DOMAINS)}, got {self.domain!r}")
        if self.task not in TASKS:
            raise UsageError(f"task must be one of {', '.join(TASKS)}, got {self.task!r}")
        if self.modality not in MODALITIES:
            raise UsageError(f"modality must be one of {', '.join(MODALITIES)}, got {self.modality!r}")
        if self.modality == "mixed" and (self.image_fraction is None or not 0.0 <= self.image_fraction <= 1.0):
            raise UsageError(f"modality mixed needs image_fraction in [0, 1], got {self.image_fraction!r}")
        if self.mix_per not in MIX_UNITS:
            raise UsageError(f"mix_per must be one of {', '.join(MIX_UNITS)}, got {self.mix_per!r}")
        if self.mix_per != "action" and self.modality != "mixed":
            raise UsageError("mix_per applies to modality mixed")
        if self.modality_batches and (self.modality != "mixed" or self.mix_per != "trajectory"):
            raise UsageError("modality_batches needs modality mixed with mix_per trajectory (whole trajectories "
                             "of one modality)")
        if self.text_first_batches and not self.modality_batches:
            raise UsageError("text_first_batches orders modality batches: set modality_batches: true")
        if self.targets not in TARGETS:
            raise UsageError(f"targets must be one of {', '.join(TARGETS)}, got {self.targets!r}")
        if self.targets == "self_text" and self.task != "tracking":
            raise UsageError("targets self_text is a tracking stage; the perception task has its own targets")
        if self.targets == "self_text" and self.modality == "text":
            raise UsageError("targets self_text distils text answers into image prompts: set modality image or mixed")
        if not 0.0 <= self.perception_uniform_fraction <= 1.0:
            raise UsageError(f"perception_uniform_fraction must be in [0, 1], got {self.perception_uniform_fraction}")
        if self.perception_uniform_fraction and self.task != "perception":
            raise UsageError("perception_uniform_fraction applies to the perception task only")
        if self.trainable not in TRAINABLE:
            raise UsageError(f"trainable must be one of {', '.join(TRAINABLE)}, got {self.trainable!r}")
        if self.self_text_max_new_tokens < 1 or self.self_text_batch_size < 1:
            raise UsageError("self_text_max_new_tokens and self_text_batch_size must be >= 1")
        if self.demo_style not in DEMO_STYLES:
            raise UsageError(f"demo_style must be one of {', '.join(DEMO_STYLES)}, got {self.demo_style!r}")
        if self.num_actions < 0 or self.num_demonstrations < 1:
            raise UsageError("num_actions must be >= 0 and num_demonstrations >= 1")
        if self.official == (self.dataset_path is not None):
            raise UsageError("give exactly one of dataset_path (a generated dataset) or official: true")
        if self.official and self.generate_data_if_missing:
            raise UsageError("generate_data_if_missing needs dataset_path, not the official data")
        if self.min_num_actions is not None and not 1 <= self.min_num_actions <= self.num_actions:
            raise UsageError(f"min_num_actions must be in 1..num_actions ({self.num_actions}), got {self.min_num_actions}")
        if self.stop_at_accuracy is not None and not 0.0 < self.stop_at_accuracy <= 1.0:
            raise UsageError(f"stop_at_accuracy must be in (0, 1], got {self.stop_at_accuracy}")
        if self.stop_metric not in STOP_METRICS or (self.stop_metric != "accuracy" and
                                                    (self.domain != "chess" or self.task != "tracking")):
            raise UsageError(f"stop_metric must be accuracy (or changed_square_accuracy for chess tracking), "
                             f"got {self.stop_metric!r}")
        if self.stop_check_modality is not None and (self.stop_check_modality not in ("text", "image")
                                                     or self.task != "tracking"):
            raise UsageError(f"stop_check_modality must be text or image (tracking only), got "
                             f"{self.stop_check_modality!r}")
        if self.stop_check_from < 0:
            raise UsageError(f"stop_check_from must be >= 0, got {self.stop_check_from}")
        if (self.stop_check_every < 1 or self.stop_check_examples < 1 or self.stop_after_checks < 1
                or self.stop_check_dense_every < 1):
            raise UsageError("stop_check_every, stop_check_examples, stop_after_checks and stop_check_dense_every "
                             "must be >= 1")
        if self.stop_check_dense_from is not None and (
                self.stop_at_accuracy is None or not 0.0 < self.stop_check_dense_from <= self.stop_at_accuracy):
            raise UsageError(f"stop_check_dense_from must be in (0, stop_at_accuracy], got "
                             f"{self.stop_check_dense_from} (stop_at_accuracy {self.stop_at_accuracy})")

    def default_generate_counts(self) -> list[int]:
        """10% more training rows than demonstrations (repeated prefixes are skipped), 50 validation and test."""
        return [self.num_demonstrations + self.num_demonstrations // 10 + 10, 50, 50]
