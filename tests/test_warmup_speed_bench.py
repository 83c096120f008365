"""The warm-up speed bench: it times image-token counts and precisions side by side, and refuses what it cannot use."""

import importlib
import shutil

import pytest
import yaml

from tests.bench_stage import run_bench, write_stage


@pytest.fixture(scope="module")
def bench():
    return importlib.import_module("bench.warmup_speed_bench")


def test_a_missing_text_only_or_non_tiny_stage_is_refused_in_one_line(bench, monkeypatch, tmp_path):
    with pytest.raises(SystemExit, match=r"^error: .* not found: run the recipe's pipeline first"):
        run_bench(bench, monkeypatch, "--stage-config", str(tmp_path / "sft.yaml"))
    path = tmp_path / "sft.yaml"
    path.write_text(yaml.safe_dump({"domain": "chess", "modality": "text"}))
    with pytest.raises(SystemExit, match=r"^error: .* trains on text actions only"):
        run_bench(bench, monkeypatch, "--stage-config", str(path))
    path.write_text(yaml.safe_dump({"domain": "chess", "modality": "image",
                                    "model_name_or_path": str(tmp_path / "perception")}))
    with pytest.raises(SystemExit, match=r"^error: .*model holds no tiny model"):
        run_bench(bench, monkeypatch, "--stage-config", str(path))


def test_variants_cover_each_token_count_in_both_precisions(bench):
    assert list(bench.variants([64, 16]).values()) == [(64, False), (64, True), (16, False), (16, True)]


@pytest.mark.slow
def test_it_prints_each_variant_and_its_speed_up(bench, monkeypatch, capsys, tiny_gemma3_dir, shell_dataset_dir,
                                                 tmp_path):
    shutil.copytree(tiny_gemma3_dir, tmp_path / "model")  # the run's model, a sibling of where the warm-up starts
    path = write_stage(tmp_path, tmp_path / "perception", shell_dataset_dir, modality="image")
    assert run_bench(bench, monkeypatch, "--stage-config", str(path), "--tokens", "16", "4", "--steps", "2",
                 "--rounds", "1", "--num-threads", "1") == 0
    out = capsys.readouterr().out
    assert ": 2 steps x 1 rounds" in out and "CPU bfloat16 instructions: " in out
    lines = [line for line in out.splitlines() if "s/step (best round), speed-up over the first: " in line]
    assert [line.split(":")[0].strip() for line in lines] == list(bench.variants([16, 4]))
    assert lines[0].endswith("1.00x")
    with pytest.raises(SystemExit, match=r"^error: 5 image tokens: "):
        run_bench(bench, monkeypatch, "--stage-config", str(path), "--tokens", "5", "--steps", "1")
