"""Random-weight VLMs with a released model's real architecture, built offline.

`models/architectures/<name>.json` writes out the released checkpoint's config (every width, depth, attention
layout, the vocabulary size) and image settings. A folder built from it holds random weights of exactly that
shape, a tokenizer trained here with the vocabulary padded to the real size, and the real image processor (for
Gemma 3 4B IT: 896 px images, 256 tokens each), all loadable through `from_pretrained` like a checkpoint. What it
is for: measuring memory and speed (bench/gpu_check.py) where the weights cannot be downloaded. Image tokens are
exact; text is not split exactly as the released tokenizer splits it (the records say how long the prompts were).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch

from common.files import replacing_folder

ARCHITECTURES = Path(__file__).resolve().parent / "architectures"
COMPLETE_MARKER = "full_size_model_complete"
TOKENIZER_VOCAB = 4096  # trained merges; the rest of the vocabulary is filler entries up to the config's size


def architecture_names() -> list[str]:
    return sorted(path.stem for path in ARCHITECTURES.glob("*.json"))


def architecture(name: str) -> dict:
    path = ARCHITECTURES / f"{name}.json"
    if not path.is_file():
        raise ValueError(f"unknown architecture {name!r}; known: {', '.join(architecture_names())}")
    return json.loads(path.read_text())


def _padded(tokenizer, size: int):
    """The tokenizer with filler vocabulary entries `<unused_N>` up to `size` ids, so every id the model's
    embedding and output layer hold decodes to something."""
    from tokenizers import Tokenizer

    spec = json.loads(tokenizer.to_str())
    vocab = spec["model"]["vocab"]
    if len(vocab) > size:
        raise ValueError(f"the tokenizer has {len(vocab)} entries, more than the model's {size}")
    vocab.update({f"<unused_{index}>": index for index in range(len(vocab), size)})
    return Tokenizer.from_str(json.dumps(spec))


def build_tokenizer(name: str = "gemma-3-4b-it", seed: int = 0):
    """A byte-level BPE tokenizer of the architecture's vocabulary size with its family's special tokens and
    chat template (no whole-phrase tokens: prompts tokenize at about the density of a real tokenizer)."""
    from models.corpus import build_corpus
    from models.tiny import _tokens, chat_template
    from models.tokenizer import train_tokenizer, wrap_tokenizer

    spec = architecture(name)
    family = spec["config"]["model_type"]
    specials, named = _tokens(family)
    raw = train_tokenizer(build_corpus(seed=seed), specials, vocab_size=TOKENIZER_VOCAB)
    return wrap_tokenizer(_padded(raw, spec["config"]["text_config"]["vocab_size"]), named, chat_template(family))


def build_config(name: str, tokenizer, *, num_layers: int | None = None):
    """The architecture's transformers config, with the tokenizer's special-token ids; `num_layers` cuts both
    towers to that depth at the real widths (the language model keeps a full-attention layer last)."""
    from transformers import Gemma3Config

    spec = json.loads(json.dumps(architecture(name)["config"]))
    if spec.pop("model_type") != "gemma3":
        raise ValueError(f"{name}: only Gemma 3 architectures are built here")
    spec.pop("architectures", None)
    text, vision = spec["text_config"], spec["vision_config"]
    if num_layers is not None:
        text["num_hidden_layers"] = vision["num_hidden_layers"] = num_layers
        text["layer_types"] = text["layer_types"][: num_layers - 1] + ["full_attention"]
    text.update(pad_token_id=tokenizer.pad_token_id, bos_token_id=tokenizer.bos_token_id,
                eos_token_id=tokenizer.eos_token_id)
    return Gemma3Config(**spec, boi_token_index=tokenizer.boi_token_id, eoi_token_index=tokenizer.eoi_token_id,
                        image_token_index=tokenizer.image_token_id)


def build_processor(name: str, tokenizer):
    from transformers import Gemma3Processor
    from transformers.models.gemma3.image_processing_pil_gemma3 import Gemma3ImageProcessorPil

    spec = architecture(name)
    image_processor = Gemma3ImageProcessorPil(**spec["image_processor"])
    return Gemma3Processor(image_processor, tokenizer, chat_template=tokenizer.chat_template,
                           image_seq_length=spec["image_seq_length"])


def build_full_size_model(out_dir: str | os.PathLike, name: str = "gemma-3-4b-it", *, num_layers: int | None = None,
                          seed: int = 0, dtype: torch.dtype = torch.bfloat16, device: str | None = None) -> Path:
    """Write a random-weight model of architecture `name` (cut to `num_layers` when given) with its tokenizer and
    processor to `out_dir`, and return the folder. The weights are initialised on `device` (a GPU makes a 4B
    model in seconds) and saved in `dtype`. A folder whose completion marker names the same build is reused; an
    interrupted build never leaves a folder that looks done."""
    from transformers import AutoModelForImageTextToText, GenerationConfig

    from models.tiny import _stop_ids

    folder = Path(out_dir)
    wanted = f"{name} layers={num_layers or 'all'} seed={seed} dtype={str(dtype).removeprefix('torch.')}\n"
    marker = folder / COMPLETE_MARKER
    if marker.is_file() and marker.read_text() == wanted:
        return folder
    tokenizer = build_tokenizer(name, seed=seed)
    config = build_config(name, tokenizer, num_layers=num_layers)
    folder.parent.mkdir(parents=True, exist_ok=True)
    with replacing_folder(folder) as staging:
        torch.manual_seed(seed)
        with torch.device(device or "cpu"):
            model = AutoModelForImageTextToText.from_config(config, dtype=dtype)
        model.generation_config = GenerationConfig(eos_token_id=_stop_ids(tokenizer), pad_token_id=tokenizer.pad_token_id,
                                                   bos_token_id=tokenizer.bos_token_id, do_sample=False)
        model.save_pretrained(staging)
        del model
        build_processor(name, tokenizer).save_pretrained(staging)
        (staging / COMPLETE_MARKER).write_text(wanted)
    return folder
