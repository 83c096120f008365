"""The two training entry points have one shape: `main()` returns 2 with one `error:` line for every bad input,
refuses a folder holding another run, and reads the YAML recipe the same way."""

import json
import os

import pytest

from grpo import train as grpo_train
from sft_warmup import train as sft_train

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")
ENTRY_POINTS = {
    "sft": (sft_train, os.path.join(CONFIGS, "sft_shell_text_tiny.yaml")),
    "grpo": (grpo_train, os.path.join(CONFIGS, "grpo_shell_text_tiny.yaml")),
}


def _error_line(capsys, module, *argv) -> str:
    assert module.main(list(argv)) == 2
    lines = [line for line in capsys.readouterr().err.strip().splitlines() if "Warning" not in line
             and not line.startswith("  warnings.warn")]
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    return lines[0]


def _recipe(tmp_path, config, extra: str) -> str:
    path = tmp_path / "recipe.yaml"
    path.write_text(open(config).read() + extra)
    return str(path)


@pytest.mark.parametrize("name", ENTRY_POINTS)
def test_a_folder_holding_a_run_is_refused_before_anything_is_loaded(name, tmp_path, capsys, shell_dataset_dir,
                                                                     tiny_gemma3_dir):
    module, config = ENTRY_POINTS[name]
    out = tmp_path / "out"
    (out / "checkpoint-2").mkdir(parents=True)
    (out / "run_info.json").write_text("{}")
    line = _error_line(capsys, module, "--config", config, "--output_dir", str(out), "--dataset_path",
                       str(shell_dataset_dir), "--model_name_or_path", str(tiny_gemma3_dir))
    assert line.startswith(f"error: output_dir: {out} is not empty") and "--overwrite_output_dir true" in line
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint-2", "run_info.json"]


@pytest.mark.parametrize("name", ENTRY_POINTS)
@pytest.mark.parametrize("extra,message", [
    ("learning_rate: [1.0e-3\n", "is not valid YAML"),
    ("load_in_8bit: true\n", "load_in_8bit: 8-bit loading is not supported; use load_in_4bit"),
    ("learning_rat: 1.0e-5\n", "unknown key 'learning_rat'"),
])
def test_bad_recipes_are_one_error_line(name, extra, message, tmp_path, capsys):
    module, config = ENTRY_POINTS[name]
    line = _error_line(capsys, module, "--config", _recipe(tmp_path, config, extra), "--output_dir",
                       str(tmp_path / "out"))
    assert message in line
    assert not (tmp_path / "out").exists()


def test_malformed_yaml_is_named_with_its_place(tmp_path, capsys):
    path = tmp_path / "recipe.yaml"
    path.write_text("domain: shell\nreward_funcs: [shell_binary\nmax_steps: 2\n")
    line = _error_line(capsys, grpo_train, "--config", str(path))
    assert line.startswith(f"error: config: {path} is not valid YAML (") and "line 3" in line


@pytest.mark.parametrize("name", ENTRY_POINTS)
def test_a_recipe_that_is_not_a_mapping_is_one_error_line(name, tmp_path, capsys):
    path = tmp_path / "recipe.yaml"
    path.write_text("- domain: shell\n")
    assert "must hold a mapping" in _error_line(capsys, ENTRY_POINTS[name][0], "--config", str(path))


def test_a_yaml_scalar_for_a_list_setting_is_a_one_item_list(tmp_path):
    config = ENTRY_POINTS["grpo"][1]
    recipe = open(config).read().replace("reward_funcs: [shell_binary]", "reward_funcs: shell_binary")
    recipe = recipe.replace("eval_modalities: [text, image]", "eval_modalities: image")
    path = tmp_path / "recipe.yaml"
    path.write_text(recipe)
    script_args, _, _ = grpo_train.parse_args(["--config", str(path)])
    assert script_args.reward_funcs == ["shell_binary"] and script_args.eval_modalities == ["image"]
    # the same as the flags on the command line
    flags, _, _ = grpo_train.parse_args(["--config", config, "--reward_funcs", "shell_binary",
                                         "--eval_modalities", "image"])
    assert (flags.reward_funcs, flags.eval_modalities) == (script_args.reward_funcs, script_args.eval_modalities)


def test_a_missing_dataset_is_named_before_the_tiny_model_is_built(tmp_path, capsys):
    for module, config in ENTRY_POINTS.values():
        line = _error_line(capsys, module, "--config", config, "--output_dir", str(tmp_path / "out"),
                           "--dataset_path", str(tmp_path / "absent"), "--generate_data_if_missing", "false",
                           "--tiny_model_dir", str(tmp_path / "tiny"))
        assert line == f"error: dataset_path: no dataset at {tmp_path / 'absent'} (generate_data_if_missing: true " \
                       "makes one there)"
    assert not (tmp_path / "tiny").exists() and not (tmp_path / "out").exists()


def test_both_generate_a_missing_dataset_in_process_with_the_recipes_seed(tmp_path, monkeypatch):
    from data_gen import generate
    from training.inputs import ensure_dataset

    calls = []
    monkeypatch.setattr(generate, "generate_dataset", lambda *args, **kwargs: calls.append(kwargs))
    for module, config in ENTRY_POINTS.values():
        script_args, _, _ = module.parse_args(["--config", config, "--dataset_path", str(tmp_path / "d"),
                                               "--generate_seed", "7"])
        ensure_dataset(script_args)
    assert len(calls) == 2 and calls[0] == calls[1] and calls[0]["seed"] == 7
    assert json.dumps(calls[0], default=str)
