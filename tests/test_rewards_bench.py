"""The reward benchmark's straightforward scorer and the reward agree on the benchmark's own batch."""

import importlib.util
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def bench():
    path = Path(__file__).resolve().parents[1] / "bench" / "rewards_bench.py"
    spec = importlib.util.spec_from_file_location("rewards_bench", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bench_batch_is_distinct_and_both_scorers_agree(bench, capsys):
    from rewards import REWARDS

    completions, targets = bench.build_batch(400, seed=3)
    assert len(set(completions)) == 400
    assert 1800 <= sum(map(len, completions)) / 400 <= 2100
    naive = bench.naive_chess_reward(completions, targets)
    assert REWARDS["chess_per_square"](completions, final_state=targets) == naive
    assert 0.0 in naive and 1.0 in naive and any(0.0 < value < 1.0 for value in naive)
    assert bench.main(["--completions", "80", "--repeats", "1"]) == 0
    assert "identical rewards: yes" in capsys.readouterr().out
