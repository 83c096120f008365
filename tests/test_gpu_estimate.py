"""bench/gpu_estimate.py: the arithmetic behind the README's GPU estimates."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import gpu_estimate  # noqa: E402


@pytest.fixture(scope="module")
def model():
    return gpu_estimate.load_model()


@pytest.fixture(scope="module")
def settings(model):
    return {s.name: s for s in gpu_estimate.load_settings(model)}


def test_token_estimate_splits_digits_and_fen_runs_and_keeps_words_whole():
    assert gpu_estimate.gemma_tokens("The ball is under shell 3") == 6
    assert gpu_estimate.gemma_tokens("1 swap 23") == 4
    assert gpu_estimate.gemma_tokens("rnbqkbnr/pppp1ppp") == 4 + 1 + 2 + 1 + 2


def test_cache_keeps_the_sliding_layers_window_only(model):
    per_layer = model.kv_bytes_full_layer
    assert per_layer == 2 * 4 * 256 * 2
    assert gpu_estimate.kv_bytes(model, 1000) == 34 * 1000 * per_layer
    assert gpu_estimate.kv_bytes(model, 3000) == (5 * 3000 + 29 * 1024) * per_layer


def test_settings_follow_the_paper_configs(settings):
    assert {name: (s.completions, s.steps, s.images) for name, s in settings.items()} == {
        "shell text": (64, 1250, 0), "shell image": (16, 5000, 10), "chess text": (64, 1250, 0),
        "chess image": (16, 5000, 10)}
    for name in ("shell image", "chess image"):  # 10 images of 256 tokens and their markers, then the text
        assert 10 * 260 < settings[name].prompt_tokens < 10 * 260 + 500


def test_every_paper_config_fits_one_80_gb_gpu_by_the_estimate(model, settings):
    for setting in settings.values():
        found = gpu_estimate.memory(model, setting)
        assert found["peak, HF generation"] < 80e9 and found["peak, vLLM colocated, sleep mode"] < 80e9, setting.name
        assert found["reference model (bfloat16)"] == 2 * model.total


def test_the_report_says_it_estimates_and_covers_every_table_6_9_row():
    report = gpu_estimate.report()
    assert report.startswith("**Estimates, not measurements**")
    rows = [line for line in report.splitlines() if line.startswith(("| SHELL GAME", "| CHESS"))]
    assert len(rows) == 6 and all(len(row.split("|")) == 6 for row in rows)
