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
    calls, generated = [], []
    original_generate = model.generate

    def recording_generate(**inputs):  # the new token ids of each batch, in the batch's order
        output = original_generate(**inputs)
        generated.extend(output[:, inputs["input_ids"].shape[1]:].tolist())
        return output

    model.generate = recording_generate

    def run(max_new_tokens):
        calls.clear()
        generated.clear()
        backend.generate(prompts, max_new_tokens=max_new_tokens, progress=False,
                         on_batch=lambda *args: calls.append(args))
        order = [i for indices, _, _ in calls for i in indices]
        flags = {i: cut for indices, _, cuts in calls for i, cut in zip(indices, cuts)}
        ids = dict(zip(order, generated))
        return [ids[i] for i in range(len(prompts))], [flags[i] for i in range(len(prompts))]

    try:
        model.generation_config.eos_token_id = None  # nothing ends a response: every one is cut by the limit
        written, flags = run(2)
        assert flags == [True] * 3 and all(len(ids) == 2 for ids in written)
        # make the first token of the first response the end of sequence: that response stops, and so does any
        # other that writes it within the limit; the rest are cut
        first = written[0][0]
        model.generation_config.eos_token_id = first
        _, flags = run(2)
        assert flags == [first not in ids for ids in written]
        assert flags[0] is False
    finally:
        model.generation_config.eos_token_id = stop
