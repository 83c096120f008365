"""The demo recipe: one YAML file with a section per stage, checked before anything runs."""

from __future__ import annotations

from pathlib import Path

import yaml

SECTIONS = ("data", "model", "evaluation", "sft", "grpo")
TOP_KEYS = {"output_dir", "seed", "num_threads", "domain", "trained_modality", *SECTIONS}
DATA_KEYS = {"train", "validation", "test", "num_actions", "image_size"}
MODEL_KEYS = {"family", "size", "path"}  # path: reuse a folder made by models.tiny
EVAL_KEYS = {"limit", "modalities", "batch_size", "max_new_tokens", "samples_per_stage"}
# Set by the pipeline from the other sections, so a stage config cannot disagree with them.
STAGE_OWNED = {"model_name_or_path", "dataset_path", "output_dir", "domain", "modality", "num_actions",
               "image_size", "seed"}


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


def validate(config: dict) -> dict:
    if not isinstance(config, dict):
        raise ConfigError("the config must be a mapping with sections " + ", ".join(SECTIONS))
    unknown = sorted(set(config) - TOP_KEYS)
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key (known: {', '.join(sorted(TOP_KEYS))})")
    for key in ("output_dir",):
        if not isinstance(config.get(key), str) or not config[key]:
            raise ConfigError(f"{key}: a path is required")
    if config.get("domain") != "shell":
        raise ConfigError(f"domain: the demo runs the shell game, got {config.get('domain')!r}")
    if config.get("trained_modality") not in ("text", "image"):
        raise ConfigError(f"trained_modality: text or image, got {config.get('trained_modality')!r}")
    for key in ("seed", "num_threads"):
        value = config.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < (1 if key == "num_threads" else 0):
            raise ConfigError(f"{key}: an integer is required, got {value!r}")
    data = _section(config, "data", DATA_KEYS)
    for key in ("train", "validation", "test", "num_actions", "image_size"):
        _positive_int("data", data, key)
    model = _section(config, "model", MODEL_KEYS)
    if model.get("size") not in ("test", "demo"):
        raise ConfigError(f"model.size: test or demo, got {model.get('size')!r}")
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
        stage = _section(config, name, None)
        owned = sorted(set(stage) & STAGE_OWNED)
        if owned:
            raise ConfigError(f"{name}.{owned[0]}: set by the pipeline, remove it from the stage section")
    grpo = config["grpo"]
    _positive_int("grpo", grpo, "max_steps")
    if grpo.get("num_generations", 8) != 8:
        raise ConfigError("grpo.num_generations: the demo uses groups of 8")
    return config


def load_config(path: str | Path, overrides: dict | None = None) -> dict:
    """The recipe at `path`, with top-level `overrides` (such as seed or output_dir) applied, checked."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config: no such file {path}")
    try:
        config = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ConfigError(f"config: {path} is not valid YAML ({str(error).splitlines()[0]})") from None
    if isinstance(config, dict) and overrides:
        config.update({key: value for key, value in overrides.items() if value is not None})
    return validate(config)
