"""Batched greedy generation on the tiny Gemma 3: order, equivalence with one-at-a-time, state restored."""

import pytest
import torch
from PIL import Image
from transformers import AutoModelForImageTextToText, AutoProcessor

from data_gen.prompts import build_perception_prompt, build_prompt
from inference.generate import generate_responses


@pytest.fixture(scope="module")
def tiny(tiny_gemma3_dir):
    torch.manual_seed(0)
    return AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir), AutoProcessor.from_pretrained(tiny_gemma3_dir)


def _prompts():
    prompts = []
    for i, modality in enumerate(["text", "image", "mixed", "text", "image", "text", "mixed"]):
        actions = ["1 swap 2", "2 swap 3", "1 swap 3", "1 swap 2"][: 1 + i % 4]
        row = {"example_id": f"ex{i}", "initial_state": 1 + i % 3, "actions": actions,
               "states": [1] * (len(actions) + 1), "final_state": 1}
        prompts.append(build_prompt(row, "shell", "chain-of-thought", modality, 0.5))
    prompts.append(build_perception_prompt("shell", Image.new("RGB", (112, 112), "white")))
    return prompts


def test_batched_matches_one_at_a_time_in_input_order(tiny):
    model, processor = tiny
    prompts = _prompts()
    assert any(p["images"] for p in prompts) and any(not p["images"] for p in prompts)
    batches = []
    batched = generate_responses(model, processor, prompts, max_new_tokens=6, batch_size=3, progress=False,
                                 on_batch=lambda idx, texts: batches.append(idx))
    single = [generate_responses(model, processor, [p], max_new_tokens=6, progress=False)[0] for p in prompts]
    assert batched == single
    assert all(isinstance(text, str) and text for text in batched)
    assert sorted(i for batch in batches for i in batch) == list(range(len(prompts)))
    assert all(len(batch) <= 3 for batch in batches)
    # a batch never mixes prompts with and without images
    assert all(len({bool(prompts[i]["images"]) for i in batch}) == 1 for batch in batches)


def test_model_and_tokenizer_state_are_restored(tiny):
    model, processor = tiny
    processor.tokenizer.padding_side = "right"
    model.train()
    generate_responses(model, processor, _prompts()[:2], max_new_tokens=2, progress=False)
    assert processor.tokenizer.padding_side == "right"
    assert model.training
    model.eval()


def test_greedy_ignores_sampling_defaults(tiny):
    model, processor = tiny
    model.generation_config.do_sample = True
    model.generation_config.temperature = 5.0
    try:
        first = generate_responses(model, processor, _prompts()[:3], max_new_tokens=5, progress=False)
        second = generate_responses(model, processor, _prompts()[:3], max_new_tokens=5, progress=False)
    finally:
        model.generation_config.do_sample = False
        model.generation_config.temperature = None
    assert first == second


def test_empty_input_and_bad_batch_size(tiny):
    model, processor = tiny
    assert generate_responses(model, processor, [], max_new_tokens=2) == []
    with pytest.raises(ValueError, match="batch_size"):
        generate_responses(model, processor, _prompts()[:1], max_new_tokens=2, batch_size=0)
