"""The training entry points' command line: TRL's parser over a YAML recipe and flags, every problem in one line."""

from __future__ import annotations

import dataclasses
import os
import typing
from dataclasses import dataclass, field

from common.cli import OneLineErrors, UsageError
from common.constants import TINY_FAMILIES, TINY_SIZES


class ConfigError(UsageError):
    """A bad setting, reported as one line `error: <field>: <why>`."""

    def __init__(self, field_name: str, message: str):
        super().__init__(f"{field_name}: {message}")
        self.field_name = field_name


@dataclass
class TrainingScriptArguments:
    """Settings both entry points have: the output-folder policy, and a tiny model and a dataset made when absent."""

    overwrite_output_dir: bool = field(
        default=False, metadata={"help": "Remove the run already in output_dir and start again (default: refuse a "
                                         "non-empty output_dir unless resume_from_checkpoint is given)."})
    tiny_model_family: str | None = field(
        default=None, metadata={"help": "When model_name_or_path is unset or names a folder holding no model, start "
                                        "from a tiny random-weight model of this family (models.tiny)."})
    tiny_model_size: str = field(default="test", metadata={"help": "models.tiny size (test|demo)."})
    tiny_model_dir: str | None = field(
        default=None, metadata={"help": "Where the tiny model is built, or reused when complete (default: "
                                        "model_name_or_path, or runs/tiny_models/FAMILY_SIZE when that is unset)."})
    generate_data_if_missing: bool = field(
        default=False, metadata={"help": "Generate a dataset into dataset_path when the folder does not exist."})
    generate_data_counts: list[int] | None = field(
        default=None, metadata={"help": "Train, validation and test rows of a generated dataset (default per script)."})
    generate_num_actions: int | None = field(
        default=None, metadata={"help": "Actions per generated trajectory (default num_actions; may be more)."})
    generate_seed: int = field(default=0, metadata={"help": "Seed of a generated dataset."})

    def default_generate_counts(self) -> list[int]:
        raise NotImplementedError

    @property
    def generate_counts(self) -> list[int]:
        return list(self.generate_data_counts or self.default_generate_counts())

    def validate_shared(self, model_args) -> None:
        """Checks of the shared fields; raise ConfigError naming the field."""
        if self.tiny_model_family is not None and self.tiny_model_family not in TINY_FAMILIES:
            raise ConfigError("tiny_model_family", f"{self.tiny_model_family!r} is not one of {', '.join(TINY_FAMILIES)}")
        if self.tiny_model_size not in TINY_SIZES:
            raise ConfigError("tiny_model_size", f"{self.tiny_model_size!r} is not one of {', '.join(TINY_SIZES)}")
        if model_args.model_name_or_path is None and self.tiny_model_family is None:
            raise ConfigError("model_name_or_path", "a starting model is required (or tiny_model_family for a tiny one)")
        counts = self.generate_counts
        if len(counts) != 3 or any(n < 0 for n in counts):
            raise ConfigError("generate_data_counts", "give three sizes >= 0: train validation test")
        if self.generate_num_actions is not None and self.generate_num_actions < self.num_actions:
            raise ConfigError("generate_num_actions",
                              f"{self.generate_num_actions} is fewer than num_actions ({self.num_actions})")
        if getattr(model_args, "load_in_8bit", False):
            raise ConfigError("load_in_8bit", "8-bit loading is not supported; use load_in_4bit: true (QLoRA)")
        if model_args.load_in_4bit:
            import importlib.util

            if importlib.util.find_spec("bitsandbytes") is None:
                raise ConfigError("load_in_4bit", "bitsandbytes is not installed (pip install -e '.[quant]')")


def _list_fields(dataclass_types) -> set[str]:
    """Fields of the project's own argument classes typed as lists."""
    names = set()
    for cls in dataclass_types:
        if not issubclass(cls, TrainingScriptArguments):
            continue
        hints = typing.get_type_hints(cls)
        for item in dataclasses.fields(cls):
            kinds = typing.get_args(hints[item.name]) or (hints[item.name],)
            if typing.get_origin(hints[item.name]) is list or any(typing.get_origin(k) is list for k in kinds):
                names.add(item.name)
    return names


def _read_config(path: str | None) -> dict:
    import yaml

    if path is None or not os.path.isfile(path):
        raise UsageError(f"config: no such file {path}")
    try:
        with open(path, encoding="utf-8") as handle:
            config = yaml.safe_load(handle)
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        at = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
        reason = getattr(error, "problem", None) or str(error).strip().splitlines()[0]
        raise UsageError(f"config: {path} is not valid YAML ({reason}{at})") from None
    if not isinstance(config, dict):
        raise UsageError(f"config: {path} must hold a mapping of settings, not {type(config).__name__}")
    return config


def _truthy(value) -> bool:
    return value is True or (isinstance(value, str) and value.lower() in ("true", "1", "yes"))


def _flag(argv: list[str], name: str) -> bool:
    """A boolean flag's value on the command line (the last one given; a bare flag is true)."""
    position = len(argv) - 1 - argv[::-1].index(name)
    value = argv[position + 1] if position + 1 < len(argv) and not argv[position + 1].startswith("--") else "true"
    return _truthy(value)


def parse_args(dataclass_types, argv: list[str] | None = None) -> tuple:
    """Instances of `dataclass_types` from `--config FILE` and the flags after it (flags win).

    Raises UsageError (one line) for a missing or malformed config file, an unknown key or flag, a bad value, or a
    setting the configs' own checks refuse. A YAML scalar given for one of the project's list settings
    (`reward_funcs: shell_binary`) is read as a one-item list, as the same flag on the command line is.
    """
    import sys

    from trl import TrlParser

    class Parser(OneLineErrors, TrlParser):
        def set_defaults_with_config(self, **config):
            lists = _list_fields(self.dataclass_types)
            config = {key: [value] if key in lists and value is not None and not isinstance(value, list) else value
                      for key, value in config.items()}
            return super().set_defaults_with_config(**config)

    argv = list(sys.argv[1:] if argv is None else argv)
    config, config_path, given = {}, None, False
    while "--config" in argv:  # given more than once, the last one counts
        position = argv.index("--config")
        config_path, given = (argv[position + 1] if position + 1 < len(argv) else None), True
        del argv[position:position + 2]
    if given:
        config = _read_config(config_path)
        argv = ["--config", config_path, *argv]
    import torch

    use_cpu = _flag(argv, "--use_cpu") if "--use_cpu" in argv else _truthy(config.get("use_cpu"))
    if not torch.cuda.is_available() and not use_cpu:
        argv += ["--bf16", "false"]  # a GPU recipe on a machine without one: full precision (the last value wins)
    parser = Parser(dataclass_types)
    try:
        *parsed, from_config, from_cli = parser.parse_args_and_config(
            argv, return_remaining_strings=True, separate_remaining_strings=True)
    except ValueError as error:  # the configs' own __post_init__ checks (batch divisibility, bf16 without a GPU, ...)
        if isinstance(error, UsageError):
            raise
        raise UsageError(str(error).strip().splitlines()[0]) from None
    if from_config:
        raise UsageError(f"unknown key {from_config[0].lstrip('-')!r} in {config_path}")
    if from_cli:
        raise UsageError(f"unknown argument {from_cli[0]!r}")
    return tuple(parsed)


def input_errors() -> tuple[type[BaseException], ...]:
    """The errors that mean bad input (a flag, a config, a folder, a model, a dataset): both entry points print
    them as one `error: ...` line and exit with code 2."""
    from common.files import CorruptFileError
    from data_gen.errors import DataGenError
    from models.errors import ModelNotAvailableError

    return UsageError, DataGenError, ModelNotAvailableError, CorruptFileError
