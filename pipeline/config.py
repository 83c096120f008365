"""The demo recipe: one YAML file with a section per stage, checked before anything runs.

A recipe picks one of the paper's four GRPO settings (`domain: chess|shell`, `trained_modality: text|image`);
the pipeline derives what follows from them (the GRPO reward, the metrics, the report's layout).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from common.constants import DOMAINS, TINY_SIZES

TRAINED_MODALITIES = ("text", "image")
SECTIONS = ("data", "model", "evaluation", "sft", "grpo")
OPTIONAL_SECTIONS = ("perception",)  # a warm-up that teaches the model to read one action image first
TOP_KEYS = {"output_dir", "seed", "num_threads", "domain", "trained_modality", *SECTIONS, *OPTIONAL_SECTIONS}
# trajectory_actions: how long the generated games are (default num_actions); prompts use the first num_actions.
# Chess has fewer distinct three-move openings than a large split needs, so short settings cut longer games.
DATA_KEYS = {"train", "validation", "test", "num_actions", "image_size", "trajectory_actions"}
MODEL_KEYS = {"family", "size", "path", "image_tokens"}  # path: reuse a folder made by models.tiny
EVAL_KEYS = {"limit", "modalities", "batch_size", "max_new_tokens", "samples_per_stage"}
# Set by the pipeline from the other sections, so a stage config cannot disagree with them.
STAGE_OWNED = {"model_name_or_path", "dataset_path", "output_dir", "domain", "modality", "num_actions",
               "image_size", "seed"}
# Set by the pipeline for each training stage: the reward follows from the domain, and the final model must be
# saved where the next stage reads it. A recipe naming them would be silently overridden, so it is refused.
TRAINING_OWNED = {
    "sft": {"save_strategy", "task"},
    "perception": {"save_strategy", "task"},
    "grpo": {"reward_funcs", "reward_weights", "save_strategy", "save_steps", "save_total_limit", "save_only_model"},
}
OWNED_WHY = {
    "reward_funcs": "the domain picks it (chess_per_square for chess, shell_binary for shell)",
    "reward_weights": "the domain's one reward has weight 1",
    "task": "the section picks it",
}
GROUP_SIZE = 8  # the paper's GRPO group size


class ConfigError(ValueError):
    """A bad demo config, said in one line."""


def _section(config: dict, name: str, allowed: set[str] | None) -> dict:
    value = config.get(name)
    if not isinstance(value, dict):
        raise ConfigError(f"{name}: a mapping is required")
    if allowed is not None:
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise ConfigError(f"{name}.{unknown[0]}: unknown key (known: {', '.join(sorted(allowed))})")
    return value


def _positive_int(section: str, values: dict, key: str) -> None:
    value = values.get(key)
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ConfigError(f"{section}.{key}: a positive integer is required, got {value!r}")


def _training_section(config: dict, name: str) -> None:
    stage = _section(config, name, None)
    warmup_mix = set()
    if name == "sft" and "modality" in stage:
        # A tracking warm-up may mix text trajectories into an image recipe's (or images into a text recipe's):
        # the rest of the pipeline still trains and reports the recipe's trained modality.
        if stage["modality"] != "mixed":
            raise ConfigError(f"sft.modality: only mixed may be set here (the recipe's trained_modality is the "
                              f"rest), got {stage['modality']!r}")
        warmup_mix = {"modality"}
    owned = sorted(set(stage) & (STAGE_OWNED - warmup_mix))
    if owned:
        raise ConfigError(f"{name}.{owned[0]}: set by the pipeline, remove it from the stage section")
    owned = sorted(set(stage) & TRAINING_OWNED[name])
    if owned:
        why = OWNED_WHY.get(owned[0], "the pipeline saves each stage's final model where the next stage reads it")
        raise ConfigError(f"{name}.{owned[0]}: set by the pipeline ({why}); remove it from the recipe")


def validate(config: dict) -> dict:
    if not isinstance(config, dict):
        raise ConfigError("the config must be a mapping with sections " + ", ".join(SECTIONS))
    unknown = sorted(set(config) - TOP_KEYS)
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key (known: {', '.join(sorted(TOP_KEYS))})")
    for key in ("output_dir",):
        if not isinstance(config.get(key), str) or not config[key]:
            raise ConfigError(f"{key}: a path is required")
    if config.get("domain") not in DOMAINS:
        raise ConfigError(f"domain: {' or '.join(DOMAINS)}, got {config.get('domain')!r}")
    if config.get("trained_modality") not in TRAINED_MODALITIES:
        raise ConfigError(f"trained_modality: text or image, got {config.get('trained_modality')!r}")
    for key in ("seed", "num_threads"):
        value = config.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < (1 if key == "num_threads" else 0):
            raise ConfigError(f"{key}: an integer is required, got {value!r}")
    data = _section(config, "data", DATA_KEYS)
    for key in ("train", "validation", "test", "num_actions", "image_size"):
        _positive_int("data", data, key)
    if "trajectory_actions" in data:
        _positive_int("data", data, "trajectory_actions")
        if data["trajectory_actions"] < data["num_actions"]:
            raise ConfigError(f"data.trajectory_actions: {data['trajectory_actions']} is fewer than data.num_actions "
                              f"({data['num_actions']})")
    model = _section(config, "model", MODEL_KEYS)
    if model.get("size") not in TINY_SIZES:
        raise ConfigError(f"model.size: one of {', '.join(TINY_SIZES)}, got {model.get('size')!r}")
    if "image_tokens" in model:
        _positive_int("model", model, "image_tokens")
    if not model.get("path"):
        from models.tiny import image_geometry

        try:
            image_geometry(model.get("family", "gemma3"), data["image_size"], model.get("image_tokens"))
        except ValueError as error:
            raise ConfigError(f"model.image_tokens / data.image_size: {error}") from None
    evaluation = _section(config, "evaluation", EVAL_KEYS)
    for key in ("limit", "batch_size", "max_new_tokens", "samples_per_stage"):
        _positive_int("evaluation", evaluation, key)
    modalities = evaluation.get("modalities")
    if not isinstance(modalities, list) or not modalities or any(m not in ("text", "image") for m in modalities):
        raise ConfigError(f"evaluation.modalities: a list of text/image, got {modalities!r}")
    if config["trained_modality"] not in modalities:
        raise ConfigError("evaluation.modalities: must include the trained modality")
    if evaluation["limit"] > data["test"]:
        raise ConfigError(f"evaluation.limit: {evaluation['limit']} is more than data.test ({data['test']})")
    for name in ("sft", "grpo"):
        _training_section(config, name)
    if "perception" in config:
        _training_section(config, "perception")
    grpo = config["grpo"]
    _positive_int("grpo", grpo, "max_steps")
    if grpo.get("num_generations", GROUP_SIZE) != GROUP_SIZE:
        raise ConfigError(f"grpo.num_generations: the demo uses the paper's groups of {GROUP_SIZE}")
    return config


def warmup_is_mixed(config: dict) -> bool:
    """Whether the tracking warm-up learned from text and image trajectories (GRPO keeps trained_modality)."""
    return config.get("sft", {}).get("modality") == "mixed"


def setting_key(config: dict) -> str:
    """`shell-text`, `chess-image`, ...: the domain and the trained modality, as the table keys them."""
    return f"{config['domain']}-{config['trained_modality']}"


def apply_settings(config: dict, settings: list[str]) -> dict:
    """`config` with each `section.key=value` of `settings` set (the value read as YAML): a recipe's variant
    from the command line, checked as the recipe is."""
    for setting in settings:
        dotted, equals, text = setting.partition("=")
        keys = dotted.split(".")
        if not equals or not all(keys):
            raise ConfigError(f"config: --set wants section.key=value, got {setting!r}")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(f"config: --set {dotted}: {text!r} is not a YAML value") from None
        section = config
        for key in keys[:-1]:
            section = section.setdefault(key, {})
            if not isinstance(section, dict):
                raise ConfigError(f"config: --set {dotted}: {key} is not a section of the recipe")
        section[keys[-1]] = value
    return config


def load_config(path: str | Path, overrides: dict | None = None, settings: list[str] | None = None) -> dict:
    """The recipe at `path`, with top-level `overrides` (such as seed or output_dir) and `section.key=value`
    `settings` applied, checked."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config: no such file {path}")
    try:
        config = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ConfigError(f"config: {path} is not valid YAML ({str(error).splitlines()[0]})") from None
    if isinstance(config, dict) and overrides:
        config.update({key: value for key, value in overrides.items() if value is not None})
    if isinstance(config, dict) and settings:
        apply_settings(config, settings)
    return validate(config)
