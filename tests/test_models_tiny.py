import pytest
import torch
from PIL import Image

from models.loading import load_model_and_processor
from models.tiny import COMPLETE_MARKER, FAMILIES, IMAGE_TOKENS, ImageGeometry, build_tiny_model, built_as, built_geometry

NUM_IMAGES = 10
CAPTION = "The shells with the numbers highlighted green are being swapped.\n"


def _images(n=NUM_IMAGES):
    return [Image.new("RGB", (112, 112), (20 * i, 255 - 20 * i, 90)) for i in range(n)]


def _conversation(images=None):
    content = [{"type": "text", "text": "The initial state is: 2\nHere are the moves played:\n"}]
    for i in range(NUM_IMAGES):
        image_part = {"type": "image"} if images is None else {"type": "image", "image": images[i]}
        content += [image_part, {"type": "text", "text": CAPTION}]
    content.append({"type": "text", "text": "\nWhat is the final position of the ball?"})
    return [{"role": "user", "content": content}]


def _image_token_id(model):
    config = model.config
    return getattr(config, "image_token_id", None) or config.image_token_index


def _inputs(processor):
    text = processor.apply_chat_template(_conversation(), add_generation_prompt=True, tokenize=False)
    return processor(text=[text], images=[_images()], return_tensors="pt")


@pytest.fixture(scope="module", params=FAMILIES)
def tiny(request, tiny_model_factory):
    torch.set_num_threads(1)
    folder = tiny_model_factory(request.param)
    model, processor = load_model_and_processor(str(folder))
    return folder, model.eval(), processor


def test_ten_images_expand_to_sixteen_tokens_each(tiny):
    _, model, processor = tiny
    inputs = _inputs(processor)
    assert int((inputs["input_ids"] == _image_token_id(model)).sum()) == NUM_IMAGES * IMAGE_TOKENS


def test_chat_template_tokenizes_images_given_in_the_messages(tiny):
    _, model, processor = tiny
    inputs = processor.apply_chat_template(
        _conversation(_images()), add_generation_prompt=True, tokenize=True, return_dict=True, return_tensors="pt"
    )
    assert int((inputs["input_ids"] == _image_token_id(model)).sum()) == NUM_IMAGES * IMAGE_TOKENS
    assert torch.equal(inputs["input_ids"], _inputs(processor)["input_ids"])


def test_forward_and_generate(tiny):
    _, model, processor = tiny
    inputs = _inputs(processor)
    with torch.no_grad():
        logits = model(**inputs).logits
    assert logits.shape == (1, inputs["input_ids"].shape[1], len(processor.tokenizer))
    assert torch.isfinite(logits).all()
    generated = model.generate(**inputs, max_new_tokens=4, do_sample=False)
    new = generated[:, inputs["input_ids"].shape[1]:]
    assert 1 <= new.shape[1] <= 4
    assert isinstance(processor.batch_decode(new, skip_special_tokens=True)[0], str)


def test_save_and_reload_give_identical_logits(tiny, tmp_path):
    _, model, processor = tiny
    inputs = _inputs(processor)
    model.save_pretrained(tmp_path)
    processor.save_pretrained(tmp_path)
    reloaded, reprocessor = load_model_and_processor(str(tmp_path))
    again = _inputs(reprocessor)
    assert torch.equal(inputs["input_ids"], again["input_ids"])
    with torch.no_grad():
        assert torch.equal(model(**inputs).logits, reloaded.eval()(**again).logits)


def test_generation_stops_on_the_tokenizer_eos_and_pads_with_pad(tiny):
    folder, model, processor = tiny
    tokenizer = processor.tokenizer
    eos = model.generation_config.eos_token_id
    assert tokenizer.eos_token_id in (eos if isinstance(eos, list) else [eos])
    assert model.generation_config.pad_token_id == tokenizer.pad_token_id is not None
    assert (folder / COMPLETE_MARKER).is_file()


def test_complete_folder_is_reused_and_unfinished_one_rebuilt(tiny_gemma3_dir, tmp_path):
    weights = tiny_gemma3_dir / "model.safetensors"
    stamp = weights.stat().st_mtime_ns
    assert build_tiny_model(tiny_gemma3_dir) == tiny_gemma3_dir
    assert weights.stat().st_mtime_ns == stamp

    unfinished = tmp_path / "half"
    unfinished.mkdir()
    (unfinished / "config.json").write_text("{")
    build_tiny_model(unfinished)
    assert (unfinished / COMPLETE_MARKER).is_file()
    load_model_and_processor(str(unfinished))
    assert [p.name for p in tmp_path.iterdir()] == ["half"]  # no staging folder left behind


def test_demo_size_is_about_a_million_parameters(tmp_path):
    from transformers import AutoModelForImageTextToText

    from models.tiny import _BUILDERS, TEXT_SIZES, VISION_SIZES, _tokens
    from models.corpus import build_corpus
    from models.tokenizer import train_tokenizer, wrap_tokenizer

    specials, named = _tokens("gemma3")
    tok = wrap_tokenizer(train_tokenizer(build_corpus(games=5, shell_rounds=5), specials), named, "")
    config, _ = _BUILDERS["gemma3"](tok, TEXT_SIZES["demo"], VISION_SIZES["demo"])
    with torch.device("meta"):
        demo = AutoModelForImageTextToText.from_config(config)
    # 4 layers x 128: big enough to learn ten-swap tracking on a CPU in minutes, small enough to train there
    assert 1_000_000 < sum(p.numel() for p in demo.parameters()) < 3_000_000

    narrow_config, _ = _BUILDERS["gemma3"](tok, TEXT_SIZES["demo-narrow"], VISION_SIZES["demo-narrow"])
    with torch.device("meta"):
        narrow = AutoModelForImageTextToText.from_config(narrow_config)
    shapes = {name: p.shape for name, p in demo.named_parameters()}
    narrow_shapes = {name: p.shape for name, p in narrow.named_parameters()}
    assert shapes.keys() == narrow_shapes.keys()  # the same layers, heads and vision tower
    differing = {name for name in shapes if shapes[name] != narrow_shapes[name]}
    assert differing and all(".mlp." in name and "language_model" in name for name in differing)
    # the language model's MLPs, 3 x 128 x 512 weights a layer, at half the width
    assert sum(p.numel() for p in demo.parameters()) - sum(p.numel() for p in narrow.parameters()) == 4 * 3 * 128 * 256


@pytest.mark.parametrize(
    "kwargs, message",
    [({"family": "llama"}, "unknown family"), ({"size": "huge"}, "unknown size")],
)
def test_bad_family_or_size_is_rejected_before_writing(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        build_tiny_model(tmp_path / "m", **kwargs)
    assert not (tmp_path / "m").exists()


def test_a_folder_of_another_family_or_size_is_not_reused(tiny_gemma3_dir):
    marker = (tiny_gemma3_dir / COMPLETE_MARKER).read_text()
    for kwargs in ({"family": "smolvlm"}, {"size": "demo"}):
        with pytest.raises(ValueError, match="already holds a tiny gemma3 test model"):
            build_tiny_model(tiny_gemma3_dir, **kwargs)
    assert build_tiny_model(tiny_gemma3_dir, seed=7) == tiny_gemma3_dir  # another seed reuses it
    assert (tiny_gemma3_dir / COMPLETE_MARKER).read_text() == marker


def test_built_as_reads_family_and_size_from_the_marker_only(tiny_gemma3_dir, tmp_path):
    assert built_as(tiny_gemma3_dir) == ("gemma3", "test")
    (tmp_path / "config.json").write_text("{}")  # model files without the marker: not a complete tiny model
    assert built_as(tmp_path) is None


def test_built_geometry_reads_the_image_geometry_from_the_marker(tiny_gemma3_dir, tmp_path):
    assert built_geometry(tiny_gemma3_dir) == ImageGeometry(112, IMAGE_TOKENS)
    assert built_geometry(tmp_path) is None
    (tmp_path / COMPLETE_MARKER).write_text("gemma3 demo seed=3 image=224px/64")
    assert built_geometry(tmp_path) == ImageGeometry(224, 64)
    (tmp_path / COMPLETE_MARKER).write_text("gemma3 demo seed=3")  # written before markers named the geometry
    assert built_geometry(tmp_path) == ImageGeometry()


@pytest.mark.parametrize("family,size,tokens,expected", [
    ("gemma3", 112, 64, 64), ("gemma3", 224, 64, 64), ("gemma3", 112, None, 16), ("qwen2_5_vl", 224, None, 64),
    ("smolvlm", 112, 16, 16), ("qwen3_vl", 112, None, 16),
])
def test_image_geometry_per_family(family, size, tokens, expected):
    from models.tiny import image_geometry

    geometry = image_geometry(family, size, tokens)
    assert (geometry.size, geometry.tokens) == (size, expected)


@pytest.mark.parametrize("family,size,tokens,message", [
    ("gemma3", 112, 12, "square number"), ("gemma3", 112, 9, "divides the 8 x 8 patches"),
    ("gemma3", 100, None, "multiple of the 14 px patch"), ("qwen2_5_vl", 112, 64, "is 16 image tokens, not 64"),
    ("smolvlm", 126, None, "multiple of 28"), ("gemma3", 14, None, ">= 28"),
])
def test_impossible_image_geometry_is_one_line(family, size, tokens, message, tmp_path):
    from models.tiny import image_geometry

    with pytest.raises(ValueError, match=message):
        image_geometry(family, size, tokens)
    with pytest.raises(ValueError, match=message):
        build_tiny_model(tmp_path / "m", family=family, image_size=size, image_tokens=tokens)
    assert not (tmp_path / "m").exists()


def test_more_image_tokens_reach_the_model_and_are_part_of_the_folder(tmp_path):
    folder = build_tiny_model(tmp_path / "m", image_size=112, image_tokens=64)
    model, processor = load_model_and_processor(str(folder))
    inputs = _inputs(processor)
    assert int((inputs["input_ids"] == _image_token_id(model)).sum()) == NUM_IMAGES * 64
    with torch.no_grad():
        assert model(**inputs).logits.shape[1] == inputs["input_ids"].shape[1]
    assert build_tiny_model(folder, image_size=112, image_tokens=64) == folder  # the same geometry: reused
    with pytest.raises(ValueError, match=r"\(image=112px/64\), not gemma3 test \(image=112px/16\)"):
        build_tiny_model(folder)
