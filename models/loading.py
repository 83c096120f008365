"""Load any Hugging Face VLM (hub id or local folder) with its processor.

QLoRA on CPU: a 4-bit model must go through `prepare_for_training` and must not run any forward pass in eval
mode (no generate, no evaluation) before its first training step. bitsandbytes' CPU path turns a 4-bit layer
that first sees an eval-mode forward into an inference-only layer, whose LoRA adapters then get zero gradients.
On GPU this does not happen, but calling `prepare_for_training` first is right everywhere.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch
from huggingface_hub.utils import httpx
from transformers import AutoConfig, AutoModelForImageTextToText, AutoProcessor, BitsAndBytesConfig
from transformers.utils import is_torchvision_available

from models.errors import ModelNotAvailableError
from models.processors import IMAGE_ONLY_PROCESSORS, register_processors

DEFAULT_MODEL = "google/gemma-3-4b-it"
# Module names of the vision side across the supported families (Gemma 3, Qwen-VL, SmolVLM/Idefics3).
VISION_MODULES = ("vision_tower", "multi_modal_projector", "visual", "vision_model", "connector")
# What the hub client can raise when it cannot fetch: transformers turns most of it into OSError, but some network
# failures (a connection dropped mid-download, a proxy error) come through as the HTTP client's own errors.
HUB_ERRORS = (OSError, httpx.HTTPError)
DTYPES = {"auto": "auto", "bfloat16": torch.bfloat16, "float16": torch.float16, "float32": torch.float32}


def _offline() -> bool:
    return os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in ("1", "true", "yes", "on")


def _is_path(name_or_path: str) -> bool:
    """A name only a local path can have: `./x`, `../x`, `/x`, `~/x`, `a/b/c`; a hub id is `name` or `org/name`."""
    return name_or_path.startswith((".", "/", "~")) or name_or_path.count("/") > 1 or "\\" in name_or_path


def _not_available(name_or_path: str, error: Exception) -> ModelNotAvailableError:
    if not Path(name_or_path).exists() and _is_path(name_or_path):
        return ModelNotAvailableError(f"model folder {name_or_path} does not exist")
    if Path(name_or_path).exists():
        if "trust_remote_code" in str(error):
            return ModelNotAvailableError(
                f"{name_or_path} needs its own code to load: pass trust_remote_code=True only if you trust it"
            )
        lines = str(error).strip().splitlines()
        reason = lines[0][:200] if lines else type(error).__name__
        return ModelNotAvailableError(f"{name_or_path} is not a loadable model folder: {reason}")
    text = str(error).lower()
    if "gated" in text or "401" in text or "403" in text:
        return ModelNotAvailableError(
            f"model {name_or_path!r} needs a Hugging Face login: run `hf auth login`, or pass a local path"
        )
    if _offline():
        return ModelNotAvailableError(
            f"model {name_or_path!r} is not in the local cache and HF_HUB_OFFLINE is set: "
            "pass a local path to a saved model, or unset HF_HUB_OFFLINE to download it"
        )
    return ModelNotAvailableError(
        f"model {name_or_path!r} could not be fetched (no network, unknown id or no access): pass a local path "
        "to a saved model, or connect and log in with `hf auth login`"
    )


def _resolve_dtype(dtype):
    if isinstance(dtype, torch.dtype):
        return dtype
    if dtype not in DTYPES:
        raise ValueError(f"unknown dtype {dtype!r}; choose one of {', '.join(DTYPES)}")
    return DTYPES[dtype]


def _compute_dtype(dtype) -> torch.dtype:
    if isinstance(dtype, torch.dtype):
        return dtype
    if torch.cuda.is_available() and torch.cuda.is_bf16_supported():
        return torch.bfloat16
    return torch.float32


def attention_per_tower(config, requested: str | None):
    """The `attn_implementation` to load `config` with: None (transformers' default, sdpa), `requested` for every
    tower, or, for "eager", a per-sub-config dict that keeps the vision tower on sdpa.

    sdpa computes what eager computes (Gemma 3's sliding-window and bidirectional image masks reach it as masks; see
    tests/test_models_attention.py) without materialising the score matrix. A vision tower never needs eager, and
    eager over 4,096 patches per 896 px image is a [images, heads, 4096, 4096] tensor: 86 GB for the 160 images of
    one image-run generation batch.
    """
    if requested != "eager" or not getattr(config, "sub_configs", None):
        return requested
    return {key: "sdpa" if "vision" in key else "eager" for key in config.sub_configs}


def attention_implementations(model) -> dict[str, str]:
    """The attention implementation each tower of a loaded model runs: {"": top level, "text_config": ..., ...}."""
    config = model.config
    found = {"": config._attn_implementation}
    for key in getattr(config, "sub_configs", {}) or {}:
        sub = getattr(config, key, None)
        if sub is not None:
            found[key] = sub._attn_implementation
    return found


def load_config(name_or_path: str, *, revision: str | None = None, trust_remote_code: bool = False):
    """The model config, or ModelNotAvailableError with a one-line way out."""
    try:
        return AutoConfig.from_pretrained(name_or_path, revision=revision, trust_remote_code=trust_remote_code)
    except (*HUB_ERRORS, ValueError) as error:
        raise _not_available(name_or_path, error) from None


def load_processor(name_or_path: str, *, model_type: str | None = None, revision: str | None = None,
                   trust_remote_code: bool = False):
    """AutoProcessor, or the image-only subclass where the stock one would need torchvision."""
    register_processors()
    if model_type is None:
        model_type = load_config(name_or_path, revision=revision, trust_remote_code=trust_remote_code).model_type
    try:
        if model_type in IMAGE_ONLY_PROCESSORS and not is_torchvision_available():
            return IMAGE_ONLY_PROCESSORS[model_type].from_pretrained(name_or_path, revision=revision)
        return AutoProcessor.from_pretrained(name_or_path, revision=revision, trust_remote_code=trust_remote_code)
    except HUB_ERRORS as error:
        raise _not_available(name_or_path, error) from None


def load_model_and_processor(
    name_or_path: str = DEFAULT_MODEL,
    *,
    dtype="auto",
    attn_implementation: str | None = None,
    trust_remote_code: bool = False,
    load_in_4bit: bool = False,
    device_map=None,
    revision: str | None = None,
):
    """(model, processor) through AutoModelForImageTextToText and AutoProcessor.

    dtype: "auto" (the checkpoint's), "bfloat16", "float16", "float32" or a torch.dtype.
    attn_implementation: None is transformers' default (sdpa); "eager" applies to the language model only (see
    `attention_per_tower`).
    load_in_4bit: QLoRA weights (nf4, double quantisation, compute in `dtype`, or bf16 on GPUs that have it,
    else float32); see the module docstring before training such a model on CPU.
    Raises ModelNotAvailableError (one line) when the model is neither local nor downloadable.
    """
    config = load_config(name_or_path, revision=revision, trust_remote_code=trust_remote_code)
    attn_implementation = attention_per_tower(config, attn_implementation)
    kwargs = {"dtype": _resolve_dtype(dtype), "revision": revision, "trust_remote_code": trust_remote_code}
    if attn_implementation is not None:
        kwargs["attn_implementation"] = attn_implementation
    if device_map is not None:
        kwargs["device_map"] = device_map
    if load_in_4bit:
        compute = _compute_dtype(kwargs["dtype"])
        kwargs["dtype"] = compute
        kwargs["quantization_config"] = BitsAndBytesConfig(
            load_in_4bit=True,
            bnb_4bit_quant_type="nf4",
            bnb_4bit_use_double_quant=True,
            bnb_4bit_compute_dtype=compute,
            # QLoRA quantizes the language model only: a 4-bit vision tower breaks image decoding on CPU
            # and is not what LoRA trains anyway.
            llm_int8_skip_modules=list(VISION_MODULES) + ["lm_head"],
        )
    try:
        model = AutoModelForImageTextToText.from_pretrained(name_or_path, **kwargs)
    except HUB_ERRORS as error:
        raise _not_available(name_or_path, error) from None
    processor = load_processor(
        name_or_path, model_type=config.model_type, revision=revision, trust_remote_code=trust_remote_code
    )
    return model, processor


def prepare_for_training(model, *, gradient_checkpointing: bool = False):
    """Put a (possibly 4-bit) model in training mode before anything runs it; returns the model.

    For 4-bit models this is peft's `prepare_model_for_kbit_training` (layer norms in float32, input
    gradients on). Call it before wrapping with LoRA and before any forward pass (see the module docstring).
    """
    if getattr(model, "is_loaded_in_4bit", False) or getattr(model, "is_loaded_in_8bit", False):
        from peft import prepare_model_for_kbit_training

        model = prepare_model_for_kbit_training(model, use_gradient_checkpointing=gradient_checkpointing)
    elif gradient_checkpointing:
        model.gradient_checkpointing_enable()
    model.train()
    return model
