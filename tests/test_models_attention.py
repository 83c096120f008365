"""Attention per tower: sdpa by default, "eager" for the language model only, and sdpa equal to eager on Gemma 3's
sliding-window and image masks (so that eager is never needed)."""

import pytest
import torch
from PIL import Image

from models.loading import attention_implementations, load_model_and_processor
from models.tiny import FAMILIES

NUM_IMAGES = 3


def _prompt_text(processor, count):
    content = [{"type": "text", "text": "The initial state is: 2\nHere are the moves played:\n"}]
    for _ in range(count):
        content += [{"type": "image"}, {"type": "text", "text": "The shells with the numbers highlighted green are "
                                                                 "being swapped.\n"}]
    content.append({"type": "text", "text": "What is the final position of the ball?"})
    return processor.apply_chat_template([{"role": "user", "content": content}], add_generation_prompt=True,
                                         tokenize=False)


def _images(count):
    return [Image.new("RGB", (112, 112), (60 * i, 200 - 40 * i, 90)) for i in range(count)]


def _image_prompt(processor, count=NUM_IMAGES):
    return processor(text=[_prompt_text(processor, count)], images=[_images(count)], return_tensors="pt")


def _sdpa_query_lengths(monkeypatch, model, inputs) -> list[int]:
    """Query lengths of every scaled_dot_product_attention call of one forward pass."""
    lengths = []
    original = torch.nn.functional.scaled_dot_product_attention

    def spy(query, *args, **kwargs):
        lengths.append(query.shape[-2])
        return original(query, *args, **kwargs)

    monkeypatch.setattr(torch.nn.functional, "scaled_dot_product_attention", spy)
    with torch.no_grad():
        model(**inputs)
    monkeypatch.setattr(torch.nn.functional, "scaled_dot_product_attention", original)
    return lengths


@pytest.mark.parametrize("family", FAMILIES)
def test_each_tower_runs_the_chosen_attention(family, tiny_model_factory, monkeypatch):
    folder = str(tiny_model_factory(family))
    for requested, text, vision in ((None, "sdpa", "sdpa"), ("sdpa", "sdpa", "sdpa"), ("eager", "eager", "sdpa")):
        model, processor = load_model_and_processor(folder, attn_implementation=requested)
        chosen = attention_implementations(model)
        assert (chosen["text_config"], chosen["vision_config"]) == (text, vision), (requested, chosen)
        inputs = _image_prompt(processor)
        lengths = _sdpa_query_lengths(monkeypatch, model.eval(), inputs)
        text_length = inputs["input_ids"].shape[1]
        # the language model attends over the whole prompt; the vision tower over one image's patches
        assert (text_length in lengths) == (text == "sdpa"), (requested, lengths)
        assert any(length != text_length for length in lengths), (requested, lengths)


def test_gemma3_sdpa_equals_eager_on_sliding_window_padding_and_images(tiny_gemma3_dir):
    """A sliding window shorter than the prompt, a left-padded batch and bidirectional attention over image tokens:
    the masks eager applies are the masks sdpa gets."""
    torch.manual_seed(0)
    logits = {}
    for implementation in ("eager", "sdpa"):
        model, processor = load_model_and_processor(str(tiny_gemma3_dir), attn_implementation=implementation)
        model.config.text_config.sliding_window = 24  # the prompts below are ~70-90 tokens
        processor.tokenizer.padding_side = "left"
        batch = processor(text=[_prompt_text(processor, n) for n in (2, 3)], images=[_images(2), _images(3)],
                          padding=True, return_tensors="pt")
        assert batch["attention_mask"][0].eq(0).any() and batch["input_ids"].shape[1] > 24
        with torch.no_grad():
            logits[implementation] = model.eval()(**batch).logits
    mask = batch["attention_mask"].bool()
    torch.testing.assert_close(logits["sdpa"][mask], logits["eager"][mask], rtol=1e-4, atol=1e-4)
