"""grpo/train.py start-up checks: one `error: <field>: ...` line and exit code 2, nothing trained."""

import os

import pytest

from grpo import train

TINY = os.path.join(os.path.dirname(__file__), "..", "configs", "grpo_shell_text_tiny.yaml")


def _fails(capsys, *argv):
    with pytest.raises(SystemExit) as exit_info:
        train.main(list(argv))
    assert exit_info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    return lines[0]


def _write(tmp_path, text):
    path = tmp_path / "config.yaml"
    path.write_text(open(TINY).read() + text)
    return str(path)


def test_unknown_yaml_key_is_named(tmp_path, capsys):
    line = _fails(capsys, "--config", _write(tmp_path, "learning_rat: 1.0e-5\n"))
    assert "learning_rat" in line


def test_unknown_command_line_argument(capsys):
    assert "--no_such_field" in _fails(capsys, "--config", TINY, "--no_such_field", "1")


def test_bad_value_is_one_line(capsys):
    assert "--max_steps" in _fails(capsys, "--config", TINY, "--max_steps", "many")


def test_unknown_reward_name(capsys, tmp_path):
    line = _fails(capsys, "--config", TINY, "--reward_funcs", "shell_binry", "--output_dir", str(tmp_path))
    assert line.startswith("error: reward_funcs:") and "shell_binry" in line


def test_reward_weights_must_match(capsys, tmp_path):
    line = _fails(capsys, "--config", TINY, "--reward_weights", "1.0", "0.5", "--output_dir", str(tmp_path))
    assert line.startswith("error: reward_weights:")


def test_generation_batch_not_divisible_into_groups(capsys, tmp_path):
    line = _fails(capsys, "--config", TINY, "--num_generations", "3", "--output_dir", str(tmp_path))
    assert "num_generations" in line


def test_bad_modality_and_missing_mix_fraction(capsys, tmp_path):
    assert _fails(capsys, "--config", TINY, "--modality", "audio").startswith("error: modality:")
    assert _fails(capsys, "--config", TINY, "--modality", "mixed").startswith("error: image_fraction:")


def test_missing_dataset_is_named(capsys, tmp_path):
    line = _fails(capsys, "--config", TINY, "--dataset_path", str(tmp_path / "absent"),
                  "--generate_data_if_missing", "false", "--output_dir", str(tmp_path / "out"))
    assert line.startswith("error: dataset_path:")
    assert not (tmp_path / "out" / "run_info.json").exists()


def test_too_few_training_trajectories(capsys, tmp_path, shell_dataset_dir):
    line = _fails(capsys, "--config", TINY, "--dataset_path", str(shell_dataset_dir), "--num_train_trajectories", "1000",
                  "--output_dir", str(tmp_path / "out"))
    assert line.startswith("error: num_train_trajectories:")


def test_vllm_asked_for_but_not_installed(capsys, tmp_path):
    import importlib.util

    if importlib.util.find_spec("vllm") is not None:  # an optional extra, absent from the test environment
        pytest.skip("vLLM is installed here")
    assert _fails(capsys, "--config", TINY, "--use_vllm", "true").startswith("error: use_vllm:")


@pytest.mark.parametrize(("name", "learning_rate", "batch"), [
    ("grpo_chess_text", 5e-7, 4), ("grpo_shell_text", 1e-7, 4),
    ("grpo_chess_image", 5e-7, 1), ("grpo_shell_image", 5e-7, 1)])
def test_paper_configs_hold_table_6_2(name, learning_rate, batch):
    from grpo.config import validate_script_args

    path = os.path.join(os.path.dirname(TINY), f"{name}.yaml")
    # use_cpu: bf16 is refused on a machine without a GPU; nothing else changes
    script_args, training_args, model_args = train.parse_args(["--config", path, "--use_cpu", "true"])
    validate_script_args(script_args, training_args, model_args)
    assert training_args.optim == "adafactor" and training_args.learning_rate == learning_rate
    assert training_args.per_device_train_batch_size == batch and training_args.gradient_accumulation_steps == 16
    assert training_args.num_generations == 8 and training_args.generation_batch_size == batch * 16
    assert (script_args.num_actions, script_args.num_train_trajectories) == (10, 10000)
    assert training_args.max_completion_length >= 1024 and training_args.beta == 0.04
    written = {line.split(":")[0] for line in open(path) if line[:1].isalpha()}
    for unset_by_paper in ("beta", "loss_type", "temperature", "max_completion_length", "epsilon",
                           "num_iterations", "top_p", "scale_rewards", "mask_truncated_completions", "seed"):
        assert unset_by_paper in written, unset_by_paper
