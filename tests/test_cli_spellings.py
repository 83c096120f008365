"""One spelling for the output folder of the project's own commands, `--output-dir`; the others in use (`--output`,
`--out`, TRL's `--output_dir`) are aliases that mean the same. The training scripts keep TRL's `--output_dir`."""

import pytest

from common.cli import OUTPUT_DIR_ALIASES, OUTPUT_DIR_FLAG
from data_gen.cli import _export_parser, _generate_parser
from evaluation.cli import build_parser as evaluation_parser
from models.__main__ import _parser as models_parser
from pipeline.demo import build_parser as demo_parser
from pipeline.table import build_parser as table_parser

COMMANDS = {
    "data_gen": (_generate_parser, ["--domain", "shell"]),
    "data_gen export": (_export_parser, ["data/shell"]),
    "models tiny": (models_parser, ["tiny"]),
    "evaluation run": (evaluation_parser, ["run", "--model", "m"]),
    "evaluation represent": (evaluation_parser, ["represent", "--model", "m", "--domain", "shell"]),
    "pipeline.demo": (demo_parser, ["--config", "configs/demo.yaml"]),
    "pipeline.table": (table_parser, []),
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("flag", [OUTPUT_DIR_FLAG, *OUTPUT_DIR_ALIASES])
def test_every_command_takes_one_output_folder_under_each_spelling(command, flag):
    build, argv = COMMANDS[command]
    args = build().parse_args([*argv, flag, "runs/somewhere"])
    assert args.output_dir == "runs/somewhere"


@pytest.mark.parametrize("command", COMMANDS)
def test_help_names_the_one_spelling_first(command):
    build, _ = COMMANDS[command]
    parser = build()
    if command.startswith("evaluation"):
        parser = parser._subparsers._group_actions[0].choices[command.split()[1]]
    elif command == "models tiny":
        parser = parser._subparsers._group_actions[0].choices["tiny"]
    assert any(action.option_strings[:1] == [OUTPUT_DIR_FLAG] for action in parser._actions)


def test_training_scripts_keep_trls_output_dir():
    from grpo.train import parse_args

    _, training_args, _ = parse_args(["--config", "configs/grpo_shell_text_tiny.yaml", "--output_dir", "runs/x"])
    assert training_args.output_dir == "runs/x"
