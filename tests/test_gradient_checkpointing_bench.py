"""The gradient checkpointing bench: it trains an SFT or a GRPO stage with checkpointing on and off, and reports
what checkpointing changes in the weights."""

import importlib

import pytest
import yaml

from tests.bench_stage import assert_refuses_a_missing_stage, one_round, write_stage


@pytest.fixture(scope="module")
def bench():
    return importlib.import_module("bench.gradient_checkpointing_bench")


def _grpo_stage(folder, model, dataset) -> str:
    """The tiny shell text GRPO config as the pipeline writes a stage: full fine-tuning of `model` on `dataset`, one
    prompt of four completions a step."""
    stage = yaml.safe_load(open("configs/grpo_shell_text_tiny.yaml"))
    for key in ("tiny_model_dir", "tiny_model_family", "tiny_model_size", "generate_data_if_missing",
                "generate_data_counts", "generate_num_actions", "use_peft", "lora_r", "lora_alpha", "lora_dropout",
                "activation_checkpointing"):
        stage.pop(key)
    stage.update(model_name_or_path=str(model), dataset_path=str(dataset), per_device_train_batch_size=4,
                 gradient_accumulation_steps=1, num_train_trajectories=4, beta=0.0, output_dir=str(folder / "grpo"))
    path = folder / "grpo.yaml"
    path.write_text(yaml.safe_dump(stage))
    return str(path)


def _report(out: str) -> tuple[list[str], float]:
    lines = [line for line in out.splitlines() if line.startswith("gradient checkpointing o")]
    difference = float(out.rsplit("largest weight difference after ", 1)[1].split(": ", 1)[1])
    return lines, difference


def test_a_missing_stage_is_refused_in_one_line(bench, monkeypatch, tmp_path):
    assert_refuses_a_missing_stage(bench, monkeypatch, str(tmp_path / "grpo.yaml"))


@pytest.mark.slow
def test_sft_weights_do_not_depend_on_checkpointing(bench, monkeypatch, capsys, tiny_gemma3_dir, shell_dataset_dir,
                                                   tmp_path):
    path = write_stage(tmp_path, tiny_gemma3_dir, shell_dataset_dir, modality="text")
    lines, difference = _report(one_round(bench, monkeypatch, capsys, path, steps=2))
    assert [line.split(":")[0] for line in lines] == ["gradient checkpointing on ", "gradient checkpointing off"]
    assert difference == 0.0


@pytest.mark.slow
def test_a_grpo_stage_trains_without_its_evaluations_and_checkpointing_changes_no_weight(
        bench, monkeypatch, capsys, tiny_gemma3_dir, shell_dataset_dir, tmp_path):
    path = _grpo_stage(tmp_path, tiny_gemma3_dir, shell_dataset_dir)
    lines, difference = _report(one_round(bench, monkeypatch, capsys, path, steps=1))
    assert len(lines) == 2
    assert difference == 0.0
    assert not (tmp_path / "grpo").exists()  # the bench trains in its own scratch folders
