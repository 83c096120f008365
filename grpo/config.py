"""Script arguments of grpo/train.py and the start-up checks that name the offending field."""

from __future__ import annotations

from dataclasses import dataclass, field

from common.constants import DOMAINS, MODALITIES, TRAINABLE
from training.args import ConfigError, TrainingScriptArguments

__all__ = ["ConfigError", "ScriptArguments", "modality_key", "validate_script_args"]


@dataclass
class ScriptArguments(TrainingScriptArguments):
    """Project settings next to TRL's GRPOConfig and ModelConfig (trust_remote_code is GRPOConfig's own)."""

    domain: str = field(default="shell", metadata={"help": "chess or shell."})
    modality: str = field(default="text", metadata={"help": "Trained modality: text, image or mixed."})
    image_fraction: float | None = field(
        default=None, metadata={"help": "With modality mixed: probability that an action is shown as an image."}
    )
    mix_per: str = field(
        default="action",
        metadata={"help": "With modality mixed: 'action' (each action an image with probability image_fraction, "
                          "as the benchmark's mixed setting) or 'trajectory' (each trajectory all images with "
                          "probability image_fraction, else all text; every generation batch holds one of the two)."},
    )
    alignment_coef: float = field(
        default=0.0,
        metadata={"help": "Weight of the cross-modal alignment term: per completion of a text prompt, the KL from the "
                          "policy on that text prompt to the policy on the image prompt of the same trajectory, over "
                          "the completion tokens (the text side is not trained by it). 0: plain GRPO. modality text."},
    )
    alignment_estimator: str = field(
        default="full",
        metadata={"help": "full (exact KL over the vocabulary per token) or sampled (k3 estimate on the sampled "
                          "tokens, no vocabulary-sized logits: for large vocabularies)."},
    )
    trainable: str = field(
        default="all",
        metadata={"help": "all; language: freeze the vision tower and projector (models.trainable), so that GRPO "
                          "cannot unlearn what a perception warm-up taught them; vision: only those. Full weights, "
                          "not with use_peft."},
    )
    num_actions: int = field(default=10, metadata={"help": "Actions per training trajectory."})
    num_train_trajectories: int = field(default=10000, metadata={"help": "Training trajectories (prompts)."})
    dataset_path: str | None = field(
        default=None, metadata={"help": "Local dataset folder (python -m data_gen); the official data when unset."}
    )
    prompt_style: str = field(default="chain-of-thought", metadata={"help": "Prompt style of data_gen.prompts."})
    reward_funcs: list[str] = field(
        default_factory=lambda: ["shell_binary"],
        metadata={"help": "Reward names from rewards.REWARDS; weights are GRPOConfig's reward_weights."},
    )
    image_size: int | None = field(default=None, metadata={"help": "Rendered action image size in pixels."})
    effective_batch_size: int | None = field(
        default=None,
        metadata={"help": "Completions per optimizer step the recipe is written for (per_device_train_batch_size x "
                          "gradient_accumulation_steps x processes); checked at start-up. Unset: not checked."},
    )

    # Cross-modal evaluation callback
    cross_modal_eval: bool = field(default=True, metadata={"help": "Run the cross-modal evaluation callback."})
    eval_every_steps: int = field(default=50, metadata={"help": "Cross-modal evaluation every N steps (0: off)."})
    eval_num_examples: int = field(default=100, metadata={"help": "Validation examples decoded per modality."})
    eval_modalities: list[str] = field(
        default_factory=lambda: ["text", "image"], metadata={"help": "Modalities decoded by the callback."}
    )
    eval_image_fraction: float = field(default=0.5, metadata={"help": "Image fraction of the mixed evaluation."})
    eval_max_new_tokens: int = field(default=1024, metadata={"help": "Greedy decoding budget of the callback."})
    eval_batch_size: int = field(default=8, metadata={"help": "Decoding batch size of the callback."})
    cross_modal_eval_on_start: bool = field(default=True, metadata={"help": "Decode before the first step (the base model)."})
    cross_modal_representations: bool = field(
        default=False,
        metadata={"help": "At each cross-modal evaluation also compare the hidden states of the text and image "
                          "prompts of the same validation trajectories (inference.representations: per-layer CKA "
                          "and cross-modal probe accuracy), as lines of cross_modal_eval.jsonl."},
    )
    representation_num_examples: int | None = field(
        default=None, metadata={"help": "Validation trajectories in that comparison (default: eval_num_examples)."}
    )

    # Diagnostics
    num_samples_to_save: int = field(
        default=4, metadata={"help": "Completions per logging step appended to samples.jsonl (0: none)."}
    )

    def default_generate_counts(self) -> list[int]:
        return [64, 16, 16]


def validate_script_args(script_args: ScriptArguments, training_args, model_args) -> None:
    """Checks that need no data; raise ConfigError naming the field."""
    from data_gen.prompts import STYLES
    from rewards import REWARDS

    if script_args.domain not in DOMAINS:
        raise ConfigError("domain", f"{script_args.domain!r} is not one of {', '.join(DOMAINS)}")
    if script_args.modality not in MODALITIES:
        raise ConfigError("modality", f"{script_args.modality!r} is not one of {', '.join(MODALITIES)}")
    for name in ("image_fraction", "eval_image_fraction"):
        value = getattr(script_args, name)
        if value is not None and not 0.0 <= value <= 1.0:
            raise ConfigError(name, f"{value} is not in [0, 1]")
    if script_args.modality == "mixed" and script_args.image_fraction is None:
        raise ConfigError("image_fraction", "modality mixed needs an image_fraction")
    from data_gen.mixing import MIX_UNITS

    if script_args.mix_per not in MIX_UNITS:
        raise ConfigError("mix_per", f"{script_args.mix_per!r} is not one of {', '.join(MIX_UNITS)}")
    if script_args.mix_per != "action" and script_args.modality != "mixed":
        raise ConfigError("mix_per", "applies to modality mixed")
    if script_args.trainable not in TRAINABLE:
        raise ConfigError("trainable", f"{script_args.trainable!r} is not one of {', '.join(TRAINABLE)}")
    if script_args.trainable != "all" and model_args.use_peft:
        raise ConfigError("trainable", f"{script_args.trainable} trains full weights; it does not combine with use_peft")
    if script_args.alignment_coef < 0:
        raise ConfigError("alignment_coef", f"must be >= 0, got {script_args.alignment_coef}")
    if script_args.alignment_coef and script_args.modality != "text":
        raise ConfigError("alignment_coef", "the alignment term pairs text training prompts with their image "
                                            "prompts: it needs modality text")
    if script_args.alignment_estimator not in ("full", "sampled"):
        raise ConfigError("alignment_estimator", f"{script_args.alignment_estimator!r} is not full or sampled")
    for name in ("num_actions", "num_train_trajectories", "eval_num_examples", "eval_max_new_tokens",
                 "eval_batch_size"):
        if getattr(script_args, name) < 1:
            raise ConfigError(name, f"must be at least 1, got {getattr(script_args, name)}")
    if script_args.cross_modal_representations:
        count = script_args.representation_num_examples or script_args.eval_num_examples
        if count < 4:
            raise ConfigError("representation_num_examples", f"the probes need at least 4 trajectories, got {count}")
        if count > script_args.eval_num_examples:
            raise ConfigError("representation_num_examples", f"{count} is more than eval_num_examples "
                                                             f"({script_args.eval_num_examples})")
    if script_args.eval_every_steps < 0:
        raise ConfigError("eval_every_steps", "must be 0 (off) or positive")
    if script_args.prompt_style not in STYLES:
        raise ConfigError("prompt_style", f"{script_args.prompt_style!r} is not one of {', '.join(STYLES)}")
    if script_args.prompt_style == "fen-trace" and script_args.domain != "chess":
        raise ConfigError("prompt_style", "'fen-trace' is a chess prompt")
    for modality in script_args.eval_modalities:
        if modality not in MODALITIES:
            raise ConfigError("eval_modalities", f"{modality!r} is not one of {', '.join(MODALITIES)}")
    if not script_args.reward_funcs:
        raise ConfigError("reward_funcs", "at least one reward is needed")
    for name in script_args.reward_funcs:
        if name not in REWARDS:
            raise ConfigError("reward_funcs", f"unknown reward {name!r} (known: {', '.join(sorted(REWARDS))})")
    weights = training_args.reward_weights
    if weights is not None and len(weights) != len(script_args.reward_funcs):
        raise ConfigError(
            "reward_weights", f"{len(weights)} weights for {len(script_args.reward_funcs)} reward_funcs"
        )
    script_args.validate_shared(model_args)
    if script_args.generate_data_if_missing and script_args.dataset_path is None:
        raise ConfigError("dataset_path", "generate_data_if_missing needs a dataset_path to write to")
    if training_args.use_vllm:
        import importlib.util

        if importlib.util.find_spec("vllm") is None:
            raise ConfigError("use_vllm", "vLLM is not installed (pip install -e '.[vllm]')")
    _check_effective_batch(script_args, training_args)
    group_total = training_args.generation_batch_size
    if group_total % training_args.num_generations:
        raise ConfigError(
            "num_generations",
            f"generation batch of {group_total} completions does not divide into groups of "
            f"{training_args.num_generations}",
        )


def _check_effective_batch(script_args: ScriptArguments, training_args) -> None:
    """Several processes multiply the batch: the recipe's effective batch stays only if accumulation shrinks."""
    target = script_args.effective_batch_size
    if target is None:
        return
    per_device, processes = training_args.per_device_train_batch_size, training_args.world_size
    actual = per_device * training_args.gradient_accumulation_steps * processes
    if actual == target:
        return
    where = f"{per_device} per device x {training_args.gradient_accumulation_steps} accumulated x {processes} processes"
    if target % (per_device * processes) == 0:
        fix = f"pass --gradient_accumulation_steps {target // (per_device * processes)}"
    else:
        fix = f"use a process count that divides {target // per_device}, or change per_device_train_batch_size"
    raise ConfigError("gradient_accumulation_steps",
                      f"{where} = {actual} completions per optimizer step, but the recipe is written for {target}: {fix}")


def modality_key(modality: str, image_fraction: float | None) -> str:
    """Key used in logs and summaries: text, image, mixed0.5 (as evaluation's summary keys)."""
    return f"mixed{image_fraction:g}" if modality == "mixed" else modality
