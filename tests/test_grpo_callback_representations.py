"""The GRPO callback's cross_modal_representations option: per-layer CKA and probe transfer at each evaluation,
as lines of cross_modal_eval.jsonl that the accuracy readers skip, a plot against the step, and resume."""

from pathlib import Path

import pytest

from grpo.report import read_eval_lines, read_representation_lines

CONFIG = str(Path(__file__).resolve().parents[1] / "configs" / "grpo_shell_text_tiny.yaml")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, tiny_gemma3_dir, shell_dataset_dir):
    from grpo import train
    from grpo.config import validate_script_args

    out = tmp_path_factory.mktemp("represent") / "run"
    script, training, model = train.parse_args([
        "--config", CONFIG, "--model_name_or_path", str(tiny_gemma3_dir), "--dataset_path", str(shell_dataset_dir),
        "--output_dir", str(out), "--max_steps", "2", "--max_completion_length", "4", "--eval_every_steps", "1",
        "--eval_num_examples", "6", "--eval_max_new_tokens", "4", "--cross_modal_representations", "true",
        "--representation_num_examples", "5", "--save_strategy", "no", "--num_train_trajectories", "8"])
    validate_script_args(script, training, model)
    trainer, _ = train.build_trainer(script, training, model)
    trainer.train()
    return out, trainer


def test_one_representation_line_per_evaluation_and_accuracy_lines_as_before(run_dir):
    out, trainer = run_dir
    path = str(out / "cross_modal_eval.jsonl")
    accuracy, representations = read_eval_lines(path), read_representation_lines(path)
    assert sorted((line["step"], line["modality"]) for line in accuracy) == [
        (s, m) for s in (0, 1, 2) for m in ("image", "text")]
    assert [line["step"] for line in representations] == [0, 1, 2]
    for line in representations:
        assert [layer["layer"] for layer in line["layers"]] == [0, 1, 2]  # embeddings + two decoder blocks
        for layer in line["layers"]:
            assert 0.0 <= layer["cka"] <= 1.0 + 1e-9 and 0.0 <= layer["probe_text_to_image"] <= 1.0
    logged = {key for entry in trainer.state.log_history for key in entry}
    assert "cross_modal/shell-representations/layer2/cka" in logged and "cross_modal/shell-text/accuracy" in logged


def test_the_report_plots_them_against_the_step(run_dir):
    out, _ = run_dir
    assert (out / "cross_modal_representations.png").stat().st_size > 0
    assert "BASE (step 0)" in (out / "cross_modal_table.md").read_text()


def test_a_resumed_run_does_not_measure_a_step_twice(run_dir, tmp_path):
    from types import SimpleNamespace

    from grpo.callbacks import CrossModalEvalCallback

    out, trainer = run_dir
    callback = next(c for c in trainer.callback_handler.callbacks if isinstance(c, CrossModalEvalCallback))
    log = tmp_path / "cross_modal_eval.jsonl"
    log.write_text((out / "cross_modal_eval.jsonl").read_text())
    callback.output_dir, callback.path, callback.eval_on_start = str(tmp_path), str(log), False
    callback.on_train_begin(None, SimpleNamespace(global_step=2, is_world_process_zero=True, max_steps=4), None)
    assert callback._represented == {0, 1, 2}
    before = log.read_text()
    callback.evaluate(2)  # everything at step 2 is recorded already
    assert log.read_text() == before


def test_representation_settings_are_checked():
    from trl import GRPOConfig, ModelConfig

    from grpo.config import ConfigError, ScriptArguments, validate_script_args

    training = GRPOConfig(output_dir="unused", per_device_train_batch_size=8, num_generations=8, use_cpu=True,
                          bf16=False, report_to=[])
    for changes, message in (({"representation_num_examples": 3}, "at least 4"),
                             ({"representation_num_examples": 500}, "more than eval_num_examples")):
        with pytest.raises(ConfigError, match=message):
            validate_script_args(ScriptArguments(cross_modal_representations=True, **changes), training,
                                 ModelConfig(model_name_or_path="m"))
