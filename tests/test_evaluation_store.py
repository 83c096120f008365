"""The responses store, setting keys, published-number lookup and report formatting (no model)."""

import json

import pytest

from evaluation.published import published_entry, published_model_name
from evaluation.report import percent
from evaluation.responses import ResponseFileError, ResponseStore
from evaluation.settings import expand_settings


def _records(n):
    return [{"index": i, "example_id": f"ex{i}", "response": "FINAL ANSWER: 1", "finished": True} for i in range(n)]


def test_append_then_load_keeps_the_latest_record_per_example(tmp_path):
    store = ResponseStore(tmp_path / "r.jsonl")
    store.append(_records(3))
    store.append([{"index": 1, "example_id": "ex1", "error": "timeout", "finished": False}])
    fresh = ResponseStore(tmp_path / "r.jsonl")
    fresh.load()
    assert sorted(fresh.records) == [0, 1, 2]
    assert sorted(fresh.finished()) == [0, 2]
    assert not fresh.needs_repair


@pytest.mark.parametrize("cut", ["no-newline", "bad-last-line"])
def test_truncated_last_line_is_dropped_on_repair(tmp_path, cut):
    path = tmp_path / "r.jsonl"
    ResponseStore(path).append(_records(3))
    data = path.read_bytes()
    path.write_bytes(data[:-10] if cut == "no-newline" else data[:-10] + b"\n")
    store = ResponseStore(path)
    store.load()
    assert sorted(store.records) == [0, 1]
    assert store.needs_repair
    store.repair()
    assert [json.loads(line)["index"] for line in path.read_text().splitlines()] == [0, 1]
    store.append(_records(3)[2:])
    again = ResponseStore(path)
    again.load()
    assert sorted(again.finished()) == [0, 1, 2] and not again.needs_repair


def test_corruption_in_the_middle_is_an_error(tmp_path):
    path = tmp_path / "r.jsonl"
    ResponseStore(path).append(_records(3))
    lines = path.read_bytes().split(b"\n")
    lines[1] = lines[1][:15]
    path.write_bytes(b"\n".join(lines))
    before = path.read_bytes()
    with pytest.raises(ResponseFileError, match="line 2"):
        ResponseStore(path).load()
    assert path.read_bytes() == before


def test_setting_keys_follow_the_contract():
    keys = expand_settings(["shell"], ["text", "mixed"], [0.5], ["chain-of-thought"], [10])
    assert list(keys) == ["shell-text", "shell-mixed0.5"]
    keys = expand_settings(["shell", "chess"], ["text"], [], ["chain-of-thought"], [1, 20])
    assert set(keys) == {"shell-text@1", "shell-text@20", "chess-text@1", "chess-text@20"}
    keys = expand_settings(["chess", "shell"], ["text", "image"], [], ["chain-of-thought", "cascaded", "fen-trace"], [10])
    assert "chess-image:cascaded" in keys and "chess-text:cascaded" not in keys
    assert "chess-text:fen-trace" in keys and "shell-text:fen-trace" not in keys


def test_published_numbers_only_for_the_same_model_and_setting():
    assert published_model_name("google/gemma-3-4b-it") == "Gemma 3 4B IT"
    assert published_model_name("gpt-4o-mini") == "GPT-4o-mini"
    assert published_model_name("gpt-4o-2024-08-06") == "GPT-4o"
    assert published_model_name("runs/grpo-gemma-3-4b-it-shell") is None
    assert published_entry("Gemma 3 4B IT", "shell", "chain-of-thought", "text", 10)["accuracy"] == (37.6, 4.2)
    assert published_entry("Gemma 3 4B IT", "shell", "chain-of-thought", "text", 20) is None
    assert published_entry("GPT-4o", "chess", "zero-shot", "image", 10)["changed_square_accuracy"] == (14.1, 0.8)


def test_percent_shows_one_decimal_and_the_half_width():
    assert percent({"accuracy": 0.916, "accuracy_ci_lower": 0.913, "accuracy_ci_upper": 0.919}) == "91.6 ± 0.3"
    assert percent({"accuracy": 1 / 3}) == "33.3"
    assert percent(None) == "-"
