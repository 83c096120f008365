"""The model size bench: it times tiny model sizes side by side, and refuses what it cannot use."""

import importlib
import shutil

import pytest
import yaml

from tests.bench_stage import run_bench, write_stage


@pytest.fixture(scope="module")
def bench():
    return importlib.import_module("bench.model_size_bench")


def test_a_missing_or_non_tiny_stage_or_an_unknown_size_is_refused_in_one_line(bench, monkeypatch, tmp_path,
                                                                                capsys):
    with pytest.raises(SystemExit, match=r"^error: .* not found: run the recipe's pipeline first"):
        run_bench(bench, monkeypatch, "--stage-config", str(tmp_path / "sft.yaml"))
    path = tmp_path / "sft.yaml"
    path.write_text(yaml.safe_dump({"domain": "chess", "modality": "text",
                                    "model_name_or_path": str(tmp_path / "model")}))
    with pytest.raises(SystemExit, match=r"^error: .*model holds no tiny model"):
        run_bench(bench, monkeypatch, "--stage-config", str(path))
    with pytest.raises(SystemExit):
        run_bench(bench, monkeypatch, "--stage-config", str(path), "--sizes", "huge")
    assert "invalid choice: 'huge'" in capsys.readouterr().err


@pytest.mark.slow
def test_it_prints_each_size_and_its_speed_up(bench, monkeypatch, capsys, tiny_gemma3_dir, shell_dataset_dir,
                                              tmp_path):
    shutil.copytree(tiny_gemma3_dir, tmp_path / "model")
    path = write_stage(tmp_path, tmp_path / "model", shell_dataset_dir, modality="text")
    assert run_bench(bench, monkeypatch, "--stage-config", path, "--sizes", "test", "demo-narrow", "--steps", "2",
                 "--rounds", "1", "--num-threads", "1") == 0
    out = capsys.readouterr().out
    assert ": 2 steps x 1 rounds, 1 threads" in out
    lines = [line for line in out.splitlines() if "s/step (best round), speed-up over the first: " in line]
    assert [line.split(":")[0].strip() for line in lines] == ["test", "demo-narrow"]
    assert lines[0].endswith("1.00x")
