"""Randomly initialised VLMs of real families, small enough for CPU tests and the demo.

Each folder holds a model, a tokenizer trained on the project's own strings, the family's chat template (as TRL
ships it), and the family's PIL image processor, by default set to 112 px images worth 16 image tokens each. The
image geometry can be chosen: a 112 px chess board shares 16 tokens among its 64 squares, which may be too coarse
to read a move from, so `image_size` and (for Gemma 3) `image_tokens` are arguments of `build_tiny_model`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import torch
from transformers import (
    AutoModelForImageTextToText,
    Gemma3Config,
    Gemma3Processor,
    GenerationConfig,
    Qwen2_5_VLConfig,
    Qwen3VLConfig,
    SmolVLMConfig,
)
from transformers.models.gemma3.image_processing_pil_gemma3 import Gemma3ImageProcessorPil
from transformers.models.qwen2_vl.image_processing_pil_qwen2_vl import Qwen2VLImageProcessorPil
from transformers.models.smolvlm.image_processing_pil_smolvlm import SmolVLMImageProcessorPil

from common.constants import TINY_FAMILIES as FAMILIES
from common.files import replacing_folder
from common.constants import TINY_SIZES as SIZES
from models.corpus import PHRASES, build_corpus
from models.processors import (
    Qwen2_5_VLImageOnlyProcessor,
    Qwen3VLImageOnlyProcessor,
    SmolVLMImageOnlyProcessor,
)
from models.tokenizer import train_tokenizer, wrap_tokenizer

IMAGE_SIZE = 112
IMAGE_TOKENS = 16
COMPLETE_MARKER = "tiny_model_complete"
TEMPLATE_FILES = {"gemma3": "gemma3", "qwen2_5_vl": "qwen2_5_vl", "qwen3_vl": "qwen3_vl", "smolvlm": "smolvlm"}


@dataclass(frozen=True)
class ImageGeometry:
    """Pixels per side of an action image and the image tokens the language model sees for it."""

    size: int = IMAGE_SIZE
    tokens: int = IMAGE_TOKENS


@dataclass(frozen=True)
class TextSize:
    hidden: int
    layers: int
    heads: int
    kv_heads: int
    intermediate: int


@dataclass(frozen=True)
class VisionSize:
    hidden: int
    layers: int
    heads: int
    intermediate: int


TEXT_SIZES = {
    "test": TextSize(hidden=128, layers=2, heads=4, kv_heads=2, intermediate=384),
    "demo": TextSize(hidden=128, layers=4, heads=4, kv_heads=2, intermediate=512),
    # half the MLP width: a chess warm-up step about 1.2x as fast on CPU (bench/model_size_bench.py)
    "demo-narrow": TextSize(hidden=128, layers=4, heads=4, kv_heads=2, intermediate=256),
}
DEMO_VISION = VisionSize(hidden=64, layers=2, heads=2, intermediate=128)
VISION_SIZES = {
    "test": VisionSize(hidden=32, layers=1, heads=2, intermediate=64),
    "demo": DEMO_VISION,
    "demo-narrow": DEMO_VISION,  # narrower in the language model only
}


def chat_template(family: str) -> str:
    import trl

    path = Path(trl.__file__).parent / "chat_templates" / f"{TEMPLATE_FILES[family]}.jinja"
    return path.read_text()


def _qwen_tokens() -> tuple[list[str], dict[str, str]]:
    specials = [
        "<|endoftext|>",
        "<|im_start|>",
        "<|im_end|>",
        "<|vision_start|>",
        "<|vision_end|>",
        "<|image_pad|>",
        "<|video_pad|>",
    ]
    named = {
        "pad_token": "<|endoftext|>",
        "eos_token": "<|im_end|>",
        "image_token": "<|image_pad|>",
        "video_token": "<|video_pad|>",
        "vision_start_token": "<|vision_start|>",
        "vision_end_token": "<|vision_end|>",
    }
    return specials, named


def _tokens(family: str) -> tuple[list[str], dict[str, str]]:
    """Special tokens (in id order) and the tokenizer attributes naming them."""
    if family == "gemma3":
        specials = [
            "<pad>",
            "<eos>",
            "<bos>",
            "<unk>",
            "<start_of_turn>",
            "<end_of_turn>",
            "<start_of_image>",
            "<end_of_image>",
            "<image_soft_token>",
        ]
        # eos is the end-of-turn marker, so generation and TRL's completion masks stop where a reply ends.
        named = {
            "pad_token": "<pad>",
            "eos_token": "<end_of_turn>",
            "bos_token": "<bos>",
            "unk_token": "<unk>",
            "boi_token": "<start_of_image>",
            "eoi_token": "<end_of_image>",
            "image_token": "<image_soft_token>",
        }
        return specials, named
    if family in ("qwen2_5_vl", "qwen3_vl"):
        return _qwen_tokens()
    specials = [
        "<|endoftext|>",
        "<|im_start|>",
        "<end_of_utterance>",
        "<image>",
        "<fake_token_around_image>",
        "<global-img>",
    ]
    named = {
        "pad_token": "<|endoftext|>",
        "bos_token": "<|im_start|>",
        "eos_token": "<end_of_utterance>",
        "image_token": "<image>",
        "fake_image_token": "<fake_token_around_image>",
        "global_image_token": "<global-img>",
        "end_of_utterance_token": "<end_of_utterance>",
    }
    return specials, named


def _mrope_section(head_dim: int, interleaved: bool) -> list[int]:
    """Rotary frequencies per (time, height, width), in the proportions of the released checkpoints."""
    half = head_dim // 2
    spatial = half * 5 // 16 if interleaved else half * 3 // 8
    return [half - 2 * spatial, spatial, spatial]


def _gemma3(tok, text: TextSize, vision: VisionSize, image: ImageGeometry = ImageGeometry()):
    head_dim = text.hidden // text.heads
    config = Gemma3Config(
        text_config={
            "vocab_size": len(tok),
            "hidden_size": text.hidden,
            "intermediate_size": text.intermediate,
            "num_hidden_layers": text.layers,
            "num_attention_heads": text.heads,
            "num_key_value_heads": text.kv_heads,
            "head_dim": head_dim,
            "query_pre_attn_scalar": head_dim,
            "sliding_window": 512,
            "layer_types": ["sliding_attention"] * (text.layers - 1) + ["full_attention"],
            "max_position_embeddings": 8192,
            "pad_token_id": tok.pad_token_id,
            "bos_token_id": tok.bos_token_id,
            "eos_token_id": tok.eos_token_id,
        },
        vision_config={
            "model_type": "siglip_vision_model",
            "hidden_size": vision.hidden,
            "intermediate_size": vision.intermediate,
            "num_hidden_layers": vision.layers,
            "num_attention_heads": vision.heads,
            "image_size": image.size,
            "patch_size": 14,  # 112 px: 8 x 8 patches, pooled 2 x 2 into 16 tokens
        },
        mm_tokens_per_image=image.tokens,
        boi_token_index=tok.boi_token_id,
        eoi_token_index=tok.eoi_token_id,
        image_token_index=tok.image_token_id,
    )
    image_processor = Gemma3ImageProcessorPil(size={"height": image.size, "width": image.size})
    processor = Gemma3Processor(image_processor, tok, chat_template=tok.chat_template, image_seq_length=image.tokens)
    return config, processor


def _qwen_text(tok, text: TextSize, interleaved: bool) -> dict:
    head_dim = text.hidden // text.heads
    rope = {"rope_type": "default", "rope_theta": 1_000_000.0, "mrope_section": _mrope_section(head_dim, interleaved)}
    if interleaved:
        rope["mrope_interleaved"] = True
    return {
        "vocab_size": len(tok),
        "hidden_size": text.hidden,
        "intermediate_size": text.intermediate,
        "num_hidden_layers": text.layers,
        "num_attention_heads": text.heads,
        "num_key_value_heads": text.kv_heads,
        "head_dim": head_dim,
        "max_position_embeddings": 8192,
        "rope_parameters": rope,
        "pad_token_id": tok.pad_token_id,
        "eos_token_id": tok.eos_token_id,
        "bos_token_id": None,
    }


def _qwen_ids(tok) -> dict:
    return {
        "image_token_id": tok.image_token_id,
        "video_token_id": tok.video_token_id,
        "vision_start_token_id": tok.vision_start_token_id,
        "vision_end_token_id": tok.vision_end_token_id,
    }


def _qwen2_5_vl(tok, text: TextSize, vision: VisionSize, image: ImageGeometry = ImageGeometry()):
    config = Qwen2_5_VLConfig(
        text_config=_qwen_text(tok, text, interleaved=False),
        vision_config={
            "depth": vision.layers,
            "hidden_size": vision.hidden,
            "intermediate_size": vision.intermediate,
            "num_heads": vision.heads,
            "out_hidden_size": text.hidden,
            "patch_size": 14,
            "spatial_merge_size": 2,
            "window_size": image.size,
            "fullatt_block_indexes": [vision.layers - 1],
        },
        **_qwen_ids(tok),
    )
    # 112 x 112 px = 8 x 8 patches of 14 px, merged 2 x 2 into 16 tokens
    pixels = image.size * image.size
    image_processor = Qwen2VLImageProcessorPil(
        size={"shortest_edge": pixels, "longest_edge": pixels}, patch_size=14, merge_size=2
    )
    return config, Qwen2_5_VLImageOnlyProcessor(image_processor, tok, chat_template=tok.chat_template)


def _qwen3_vl(tok, text: TextSize, vision: VisionSize, image: ImageGeometry = ImageGeometry()):
    side = _qwen3_side(image.size)
    config = Qwen3VLConfig(
        text_config=_qwen_text(tok, text, interleaved=True),
        vision_config={
            "depth": vision.layers,
            "hidden_size": vision.hidden,
            "intermediate_size": vision.intermediate,
            "num_heads": vision.heads,
            "out_hidden_size": text.hidden,
            "patch_size": 16,
            "spatial_merge_size": 2,
            "num_position_embeddings": (side // 16) ** 2,
            "deepstack_visual_indexes": [0],
        },
        **_qwen_ids(tok),
    )
    # Qwen3-VL patches are 16 px: a 112 px image is resized to 128 px = 8 x 8 patches, merged into 16 tokens
    pixels = side * side
    image_processor = Qwen2VLImageProcessorPil(
        size={"shortest_edge": pixels, "longest_edge": pixels}, patch_size=16, merge_size=2
    )
    return config, Qwen3VLImageOnlyProcessor(image_processor, tok, chat_template=tok.chat_template)


def _smolvlm(tok, text: TextSize, vision: VisionSize, image: ImageGeometry = ImageGeometry()):
    config = SmolVLMConfig(
        text_config={
            "model_type": "llama",
            "vocab_size": len(tok),
            "hidden_size": text.hidden,
            "intermediate_size": text.intermediate,
            "num_hidden_layers": text.layers,
            "num_attention_heads": text.heads,
            "num_key_value_heads": text.kv_heads,
            "max_position_embeddings": 8192,
            "pad_token_id": tok.pad_token_id,
            "bos_token_id": tok.bos_token_id,
            "eos_token_id": tok.eos_token_id,
        },
        vision_config={
            "hidden_size": vision.hidden,
            "intermediate_size": vision.intermediate,
            "num_hidden_layers": vision.layers,
            "num_attention_heads": vision.heads,
            "image_size": image.size,
            "patch_size": 14,  # 112 px: 8 x 8 patches, pixel-shuffled by 2 into 16 tokens
        },
        scale_factor=2,
        image_token_id=tok.image_token_id,
        pad_token_id=tok.pad_token_id,
    )
    image_processor = SmolVLMImageProcessorPil(
        do_image_splitting=False,
        size={"longest_edge": image.size},
        max_image_size={"longest_edge": image.size},
    )
    processor = SmolVLMImageOnlyProcessor(
        image_processor, tok, image_seq_len=image.tokens, chat_template=tok.chat_template
    )
    return config, processor


_BUILDERS = {"gemma3": _gemma3, "qwen2_5_vl": _qwen2_5_vl, "qwen3_vl": _qwen3_vl, "smolvlm": _smolvlm}


def _qwen3_side(size: int) -> int:
    """Qwen3-VL resizes to a multiple of 32 px (16 px patches merged 2 x 2)."""
    return -(-size // 32) * 32


def image_geometry(family: str, image_size: int = IMAGE_SIZE, image_tokens: int | None = None) -> ImageGeometry:
    """The image geometry of a tiny `family` model; ValueError (one line) when the family cannot have it.

    Gemma 3 pools its 14 px patches into any square number of tokens that divides the patch grid; the other
    families merge 2 x 2 patches, so their token count follows from the size (`image_tokens` None, or that count).
    """
    if not isinstance(image_size, int) or isinstance(image_size, bool) or image_size < 28:
        raise ValueError(f"image_size must be a whole number of pixels >= 28, got {image_size!r}")
    if family == "gemma3":
        if image_size % 14:
            raise ValueError(f"gemma3: image_size must be a multiple of the 14 px patch, got {image_size}")
        tokens = IMAGE_TOKENS if image_tokens is None else image_tokens
        patches, side = image_size // 14, round(tokens ** 0.5) if isinstance(tokens, int) and tokens > 0 else 0
        if side * side != tokens or patches % side:
            raise ValueError(f"gemma3: {image_tokens!r} image tokens must be a square number whose side divides the "
                             f"{patches} x {patches} patches of a {image_size} px image")
        return ImageGeometry(image_size, tokens)
    if family == "qwen3_vl":
        tokens = (_qwen3_side(image_size) // 32) ** 2
    else:
        if image_size % 28:
            raise ValueError(f"{family}: image_size must be a multiple of 28 px (14 px patches merged 2 x 2), "
                             f"got {image_size}")
        tokens = (image_size // 28) ** 2
    if image_tokens is not None and image_tokens != tokens:
        raise ValueError(f"{family}: a {image_size} px image is {tokens} image tokens, not {image_tokens}")
    return ImageGeometry(image_size, tokens)


def _random_image_projection(model) -> None:
    """Gemma 3 starts its image projection at zero (a released checkpoint trains it): a random tiny model would then
    see every image as the same zeros, and the vision tower would get no gradient until the projection grew. Drawn
    like the text embeddings instead, images differ from the first step."""
    projector = getattr(getattr(model, "model", None), "multi_modal_projector", None)
    weight = getattr(projector, "mm_input_projection_weight", None)
    if weight is not None:
        with torch.no_grad():
            weight.normal_(0.0, model.config.text_config.initializer_range)


def _stop_ids(tok) -> list[int]:
    ids = [tok.eos_token_id]
    if "<eos>" in tok.get_vocab():
        ids.append(tok.convert_tokens_to_ids("<eos>"))
    return ids


def _write(folder: Path, family: str, size: str, seed: int, image: ImageGeometry) -> None:
    specials, named = _tokens(family)
    raw = train_tokenizer(build_corpus(seed=seed), specials)
    tok = wrap_tokenizer(raw, named, chat_template(family), PHRASES)
    config, processor = _BUILDERS[family](tok, TEXT_SIZES[size], VISION_SIZES[size], image)
    torch.manual_seed(seed)
    model = AutoModelForImageTextToText.from_config(config)
    _random_image_projection(model)
    model.generation_config = GenerationConfig(
        eos_token_id=_stop_ids(tok),
        pad_token_id=tok.pad_token_id,
        bos_token_id=tok.bos_token_id,
        do_sample=False,
    )
    model.save_pretrained(folder)
    processor.save_pretrained(folder)
    (folder / COMPLETE_MARKER).write_text(f"{family} {size} seed={seed} image={image.size}px/{image.tokens}\n")


def _built_image(marker_words: list[str]) -> str:
    """The `image=` word of a completion marker (markers written before it existed mean the default)."""
    return next((w for w in marker_words if w.startswith("image=")), f"image={IMAGE_SIZE}px/{IMAGE_TOKENS}")


def _marker_words(folder: str | os.PathLike) -> list[str] | None:
    """The words of a tiny model folder's completion marker; None where there is none (not a complete model)."""
    marker = Path(folder) / COMPLETE_MARKER
    return marker.read_text().split() if marker.is_file() else None


def built_as(folder: str | os.PathLike) -> tuple[str, str] | None:
    """(family, size) of a complete tiny model folder, from its completion marker; None where there is none."""
    words = _marker_words(folder)
    if words is None:
        return None
    family, size = words[:2]
    return family, size


def built_geometry(folder: str | os.PathLike) -> ImageGeometry | None:
    """The image geometry a complete tiny model folder was built with; None where there is no completion marker."""
    words = _marker_words(folder)
    if words is None:
        return None
    size, tokens = _built_image(words).removeprefix("image=").split("px/")
    return ImageGeometry(size=int(size), tokens=int(tokens))


def build_tiny_model(out_dir: str | os.PathLike, family: str = "gemma3", size: str = "test", seed: int = 0,
                     image_size: int = IMAGE_SIZE, image_tokens: int | None = None) -> Path:
    """Build (or reuse) a tiny random-weight VLM of `family` in `out_dir` and return the folder.

    A folder is reused only when its completion marker, written last, is present (ValueError when it names another
    family, size or image geometry); otherwise it is rebuilt in a temporary sibling folder and moved into place, so
    an interrupted build never leaves a folder that looks done.
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; choose one of {', '.join(FAMILIES)}")
    if size not in SIZES:
        raise ValueError(f"unknown size {size!r}; choose one of {', '.join(SIZES)}")
    image = image_geometry(family, image_size, image_tokens)
    folder = Path(out_dir)
    words = _marker_words(folder)
    if words is not None:
        wanted = f"image={image.size}px/{image.tokens}"
        if words[:2] != [family, size] or _built_image(words) != wanted:  # a folder is reused whatever seed built it
            built = " ".join(words[:2]) or "unknown"
            raise ValueError(
                f"{folder} already holds a tiny {built} model ({_built_image(words)}), not {family} {size} ({wanted}): "
                "pass another folder or remove this one"
            )
        return folder
    folder.parent.mkdir(parents=True, exist_ok=True)
    with replacing_folder(folder) as staging:
        _write(staging, family, size, seed, image)
    return folder
