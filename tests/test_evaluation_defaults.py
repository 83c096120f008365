"""`python -m evaluation run` defaults to the evaluator's settings; training-side callers pass their own."""

import types

import pytest
import torch

from evaluation import runner
from evaluation.cli import build_config, build_parser
from evaluation.settings import DEFAULT_MAX_NEW_TOKENS, DEFAULT_STYLES
from inference.generate import hit_token_limit


def _config(*flags):
    return build_config(build_parser().parse_args(["run", "--model", "m", "--output", "out", *flags]))


def test_run_defaults_are_the_evaluators():
    assert DEFAULT_STYLES == ("zero-shot",) and DEFAULT_MAX_NEW_TOKENS == 4096
    config = _config()
    assert config["max_new_tokens"] == 4096 and config["limit"] == 500
    assert set(config["settings"]) == {"chess-text", "chess-image", "shell-text", "shell-image"}
    for setting in config["settings"].values():
        assert setting["style"] == "zero-shot" and setting["max_new_tokens"] == 4096 and setting["num_actions"] == 10


def test_explicit_style_and_length_are_recorded_per_setting():
    config = _config("--prompt", "chain-of-thought", "cascaded", "--max-new-tokens", "128", "--domains", "shell")
    assert {(s["style"], s["max_new_tokens"]) for s in config["settings"].values()} == {
        ("chain-of-thought", 128), ("cascaded", 128)}
    with pytest.raises(Exception, match="max-new-tokens"):
        _config("--max-new-tokens", "0")


def test_the_demo_evaluation_passes_its_own_style_and_length(tmp_path, monkeypatch):
    from pipeline import stages

    seen = {}
    monkeypatch.setattr(runner, "run", lambda config, **kwargs: seen.update(config) or {"baselines": {}})
    config = {"evaluation": {"modalities": ["text"], "limit": 3, "batch_size": 2, "max_new_tokens": 77},
              "data": {"num_actions": 10}, "domain": "shell", "trained_modality": "text"}
    stages.evaluate(config, stages.Paths(tmp_path), tmp_path / "model", "base")
    assert seen["max_new_tokens"] == 77
    assert {(s["style"], s["max_new_tokens"]) for s in seen["settings"].values()} == {("chain-of-thought", 77)}


def test_hit_token_limit():
    config = types.SimpleNamespace(eos_token_id=[1, 106])
    rows = torch.tensor([[5, 6, 7, 8], [5, 106, 0, 0], [5, 6, 7, 1], [1, 0, 0, 0]])
    assert hit_token_limit(rows, config, 4) == [True, False, False, False]
    assert hit_token_limit(rows[:, :3], config, 4) == [False] * 4  # every row stopped before the limit
    assert hit_token_limit(rows, types.SimpleNamespace(eos_token_id=7), 4) == [False, True, False, True]
    assert hit_token_limit(rows, types.SimpleNamespace(eos_token_id=None), 4) == [True] * 4


def test_hf_generation_reports_truncation(tiny_gemma3_dir):
    from transformers import AutoModelForImageTextToText, AutoProcessor

    from data_gen.prompts import build_prompt
    from evaluation.backends import HFBackend

    model = AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir)
    backend = HFBackend(model, AutoProcessor.from_pretrained(tiny_gemma3_dir), batch_size=2)
    rows = [{"example_id": f"e{i}", "initial_state": 1 + i % 3, "actions": ["1 swap 2"] * (1 + i)} for i in range(3)]
    prompts = [build_prompt(row, "shell", "zero-shot") for row in rows]
    stop = model.generation_config.eos_token_id
    calls = []

    def run(max_new_tokens):
        calls.clear()
        texts = backend.generate(prompts, max_new_tokens=max_new_tokens, progress=False,
                                 on_batch=lambda *args: calls.append(args))
        flags = {i: cut for indices, _, cuts in calls for i, cut in zip(indices, cuts)}
        return texts, [flags[i] for i in range(len(prompts))]

    try:
        model.generation_config.eos_token_id = None  # nothing ends a response: every one is cut by the limit
        texts, flags = run(2)
        assert flags == [True] * 3
        # make the first token of the first response the end of sequence: that response stops, the others
        # (which never write it) are cut
        first = backend.processor.tokenizer(texts[0], add_special_tokens=False)["input_ids"][0]
        others = [backend.processor.tokenizer(t, add_special_tokens=False)["input_ids"] for t in texts[1:]]
        assert not any(first in ids for ids in others)  # the tiny model's responses differ from the start
        model.generation_config.eos_token_id = first
        _, flags = run(2)
        assert flags == [False, True, True]
    finally:
        model.generation_config.eos_token_id = stop
