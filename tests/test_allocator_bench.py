"""The allocator bench: it trains a stage in fresh processes with glibc's defaults and with freed memory kept, and
reports what that changes in the weights and the page faults."""

import importlib

import pytest

from tests.bench_stage import assert_refuses_a_missing_stage, one_round, run_bench, write_stage


@pytest.fixture(scope="module")
def bench():
    return importlib.import_module("bench.allocator_bench")


def test_a_missing_stage_is_refused_in_one_line(bench, monkeypatch, tmp_path):
    assert_refuses_a_missing_stage(bench, monkeypatch, str(tmp_path / "sft.yaml"))


@pytest.mark.slow
def test_both_settings_train_the_same_weights(bench, monkeypatch, capsys, tiny_gemma3_dir, shell_dataset_dir,
                                               tmp_path):
    path = write_stage(tmp_path, tiny_gemma3_dir, shell_dataset_dir, modality="text")
    out = one_round(bench, monkeypatch, capsys, path, steps=2)
    lines = [line for line in out.splitlines() if "minor page faults a step" in line]
    assert [line.split(":")[0].strip() for line in lines] == ["glibc defaults", "freed memory kept"]
    assert float(out.rsplit("largest weight difference after 2 steps: ", 1)[1]) == 0.0


def test_a_failed_training_is_one_error_line(bench, monkeypatch, tmp_path):
    broken = tmp_path / "sft.yaml"
    broken.write_text("model_name_or_path: /nonexistent\ndomain: shell\n")
    with pytest.raises(SystemExit, match=r"^error: the training in .* failed: "):
        run_bench(bench, monkeypatch, "--stage-config", str(broken), "--steps", "1", "--rounds", "1")
