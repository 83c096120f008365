"""The real Gemma 3 4B IT architecture written out in the repo: its shape, tokenizer and image processing (built on
the meta device: no 4B weights on CPU)."""

import pytest
import torch
from PIL import Image
from transformers import AutoModelForImageTextToText

from models.full_size import architecture, build_config, build_processor, build_tokenizer


@pytest.fixture(scope="module")
def tokenizer():
    return build_tokenizer("gemma-3-4b-it")


def _on_meta(config):
    with torch.device("meta"):
        return AutoModelForImageTextToText.from_config(config)


def test_the_architecture_has_the_released_checkpoints_shape(tokenizer):
    spec = architecture("gemma-3-4b-it")
    config = build_config("gemma-3-4b-it", tokenizer)
    text, vision = config.text_config, config.vision_config
    assert (text.num_hidden_layers, text.hidden_size, text.num_attention_heads, text.num_key_value_heads,
            text.head_dim, text.intermediate_size, text.vocab_size, text.sliding_window) == (
        34, 2560, 8, 4, 256, 10240, 262208, 1024)
    assert text.layer_types.count("full_attention") == 5 and text.layer_types[5::6] == ["full_attention"] * 5
    assert text.rope_parameters["full_attention"] == {"rope_type": "linear", "factor": 8.0, "rope_theta": 1e6}
    assert (vision.num_hidden_layers, vision.hidden_size, vision.num_attention_heads, vision.intermediate_size,
            vision.image_size, vision.patch_size) == (27, 1152, 16, 4304, 896, 14)
    assert config.mm_tokens_per_image == 256
    model = _on_meta(config)
    assert sum(p.numel() for p in model.parameters()) == spec["parameters"] == 4_300_079_472


def test_a_cut_model_keeps_the_widths(tokenizer):
    config = build_config("gemma-3-4b-it", tokenizer, num_layers=2)
    assert config.text_config.layer_types == ["sliding_attention", "full_attention"]
    assert config.vision_config.num_hidden_layers == 2 and config.text_config.hidden_size == 2560
    assert sum(p.numel() for p in _on_meta(config).parameters()) < 1_000_000_000


def test_tokenizer_spans_the_vocabulary_and_the_processor_makes_256_tokens_per_896_px_image(tokenizer):
    assert len(tokenizer) == 262208
    assert tokenizer.decode([262207]) == "<unused_262207>"  # any id a random model samples decodes
    processor = build_processor("gemma-3-4b-it", tokenizer)
    messages = [{"role": "user", "content": [{"type": "text", "text": "Here are the moves played:\n"},
                                             {"type": "image"}, {"type": "image"}]}]
    text = processor.apply_chat_template(messages, add_generation_prompt=True, tokenize=False)
    images = [Image.new("RGB", (448, 448), (10, 200, 30)), Image.new("RGB", (448, 448), (200, 10, 30))]
    batch = processor(text=[text], images=[images], return_tensors="pt")
    assert tuple(batch["pixel_values"].shape) == (2, 3, 896, 896)
    assert int((batch["input_ids"] == tokenizer.image_token_id).sum()) == 2 * 256


def test_unknown_architecture_is_named():
    with pytest.raises(ValueError, match="unknown architecture 'gemma-9'.*gemma-3-4b-it"):
        architecture("gemma-9")
