"""The chess moves cost bench: its answer budgets follow the demonstrations' length, and it refuses what it cannot use."""

import importlib
import sys

import pytest
import yaml


@pytest.fixture(scope="module")
def bench():
    return importlib.import_module("bench.chess_moves_cost_bench")  # it imports its sibling bench the same way


class CharacterTokenizer:
    def __call__(self, text):
        return {"input_ids": list(text)}


def test_budgets_keep_the_recipes_margin_and_grow_with_the_moves(bench, chess_dataset_dir):
    from data_gen.loader import load_split
    from data_gen.schema import truncate_row
    from sft_warmup.demonstrations import make_demonstration

    rows = list(load_split("chess", path=str(chess_dataset_dir), split="test", images=False))
    tokenizer = CharacterTokenizer()
    assert bench.answer_budget(rows, 3, tokenizer, 200, 3) == 200
    longest = {n: max(len(make_demonstration(truncate_row(row, n), "chess", "update")) for row in rows) for n in (3, 10)}
    assert bench.answer_budget(rows, 10, tokenizer, 200, 3) == -(-longest[10] * 200 // longest[3])
    assert longest[10] > 2 * longest[3]


def _main(bench, monkeypatch, *args):
    monkeypatch.setattr(sys, "argv", ["chess_moves_cost_bench.py", *args])
    return bench.main()


def test_a_folder_that_is_not_a_finished_chess_run_is_refused_in_one_line(bench, monkeypatch, tmp_path):
    with pytest.raises(SystemExit, match=r"^error: .* is not a finished chess run"):
        _main(bench, monkeypatch, "--run", str(tmp_path))
    (tmp_path / "stages").mkdir()
    (tmp_path / "stage_configs").mkdir()
    (tmp_path / "stage_configs" / "sft.yaml").write_text(yaml.safe_dump({"domain": "shell", "num_actions": 10}))
    with pytest.raises(SystemExit, match=r"^error: .* is a shell run, not chess$"):
        _main(bench, monkeypatch, "--run", str(tmp_path))
    (tmp_path / "stage_configs" / "sft.yaml").write_text(yaml.safe_dump({"domain": "chess", "num_actions": 3}))
    with pytest.raises(SystemExit, match=r"^error: --moves must include the run's own 3 moves"):
        _main(bench, monkeypatch, "--run", str(tmp_path), "--moves", "5", "10")
