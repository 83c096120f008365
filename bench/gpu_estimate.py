"""Estimated GPU memory and time of the paper's four GRPO runs, and GPU hours per row of Table 6.9 (NOT measured).

    python bench/gpu_estimate.py            # the tables and the arithmetic behind them, as in the README

Arithmetic, not a measurement: parameter shapes come from models/architectures/gemma-3-4b-it.json (exact), prompt
lengths from the benchmark's own prompts (image tokens exact, text tokens estimated for Gemma's tokenizer), the
settings from configs/grpo_*.yaml; throughput comes from the ASSUMPTIONS below. bench/gpu_check.py measures the same
quantities on a GPU; where its figures exist they replace these.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

GB = 1e9
ASSUMPTIONS = {
    "gpu": "one H100 SXM, 80 GB",
    "gpu_memory_bytes": 80e9,
    "bf16_peak_flops": 989e12,
    "training_mfu": 0.35,           # share of peak the trainer's passes reach (PyTorch eager, checkpointing)
    "hbm_bytes_per_second": 2.0e12,  # achieved (of 3.35 TB/s) by memory-bound decoding
    "hf_step_overhead_s": 0.025,    # per HF `generate` step: Python, sampling, ~500 kernel launches for 34 layers
    "vllm_step_overhead_s": 0.002,  # per vLLM decode step (CUDA graphs)
    "vllm_weight_sync_s": 2.0,      # colocated vLLM reloading the policy's weights, once per optimizer step
    "vllm_wake_s": 1.0,             # sleep mode: vLLM's weights back from host memory and its cache re-made
    "greedy_batch_length": 1.5,     # a greedy batch of 16 runs to its longest trace: ~1.5x the typical one
    "allocator_overhead": 1.10,     # fragmentation and workspace on top of the counted tensors
}
CHAT_TEMPLATE_TOKENS = 10  # <bos><start_of_turn>user\n ... <end_of_turn>\n<start_of_turn>model\n
IMAGE_WRAPPER_TOKENS = 4   # "\n\n<start_of_image>" ... "<end_of_image>\n\n" around the 256 soft tokens
PIECES = set("pnbrqkPNBRQK")


def gemma_tokens(text: str) -> int:
    """Estimated Gemma 3 token count: one per digit (Gemma splits digits) and punctuation mark, one per common
    English word (a 262k vocabulary holds them whole; long words 2), and one per two piece letters of a FEN run."""
    count = 0
    for piece in re.findall(r"\d|[A-Za-z]+|[^\sA-Za-z\d]|\n", text):
        if piece.isalpha():
            count += math.ceil(len(piece) / 2) if len(piece) > 1 and set(piece) <= PIECES else math.ceil(len(piece) / 8)
        else:
            count += 1
    return count


# -- the model --------------------------------------------------------------------------------------------------
@dataclass
class Model:
    total: int
    language: int
    vision: int
    projector: int
    adafactor_floats_text: int    # factored second moments of the weights a text run steps
    adafactor_floats_image: int
    layers: int
    kv_bytes_full_layer: int      # per token and layer, bf16 K and V
    full_layers: int
    sliding_window: int
    hidden: int
    intermediate: int
    vision_layers: int
    vision_hidden: int
    vision_intermediate: int
    patches: int
    image_tokens: int


def load_model() -> Model:
    import torch
    from transformers import AutoModelForImageTextToText

    from models.full_size import architecture, build_config

    class Ids:  # special-token ids do not change any shape
        pad_token_id, bos_token_id, eos_token_id, boi_token_id, eoi_token_id, image_token_id = 0, 2, 1, 6, 7, 8

    config = build_config("gemma-3-4b-it", Ids)
    with torch.device("meta"):
        model = AutoModelForImageTextToText.from_config(config)

    def count(module):
        return sum(p.numel() for p in module.parameters())

    def adafactor(parameters):
        return sum(p.shape[0] + p.shape[1] if p.dim() == 2 else p.numel() for p in parameters)

    text, vision = config.text_config, config.vision_config
    language_side = [p for n, p in model.named_parameters() if "vision_tower" not in n]
    return Model(
        total=count(model), language=count(model.model.language_model), vision=count(model.model.vision_tower),
        projector=count(model.model.multi_modal_projector),
        adafactor_floats_text=adafactor(language_side), adafactor_floats_image=adafactor(model.parameters()),
        layers=text.num_hidden_layers, kv_bytes_full_layer=2 * text.num_key_value_heads * text.head_dim * 2,
        full_layers=text.layer_types.count("full_attention"), sliding_window=text.sliding_window,
        hidden=text.hidden_size, intermediate=text.intermediate_size, vision_layers=vision.num_hidden_layers,
        vision_hidden=vision.hidden_size, vision_intermediate=vision.intermediate_size,
        patches=(vision.image_size // vision.patch_size) ** 2, image_tokens=architecture("gemma-3-4b-it")[
            "image_seq_length"])


def kv_bytes(model: Model, length: int) -> int:
    """HF's cache for one sequence: full-attention layers keep every token, sliding ones the last window."""
    sliding = model.layers - model.full_layers
    return model.kv_bytes_full_layer * (model.full_layers * length + sliding * min(length, model.sliding_window))


# -- the settings -----------------------------------------------------------------------------------------------
@dataclass
class Setting:
    name: str
    domain: str
    modality: str
    per_device: int
    accumulation: int
    num_generations: int
    max_completion: int
    eval_every: int
    eval_examples: int
    eval_max_new_tokens: int
    eval_batch: int
    prompt_tokens: int
    trace_tokens: int
    images: int

    @property
    def completions(self) -> int:
        return self.per_device * self.accumulation

    @property
    def prompts_per_step(self) -> int:
        return self.completions // self.num_generations

    @property
    def steps(self) -> int:
        return 10_000 // self.prompts_per_step


def _rows(domain: str):
    """Ten-action rows of the built-in generators (a few suffice: the prompts differ only in their actions)."""
    import tempfile

    from data_gen.generate import generate_dataset
    from data_gen.loader import load_split

    folder = Path(tempfile.mkdtemp()) / domain
    generate_dataset(domain, folder, train=8, validation=1, test=1, num_actions=10, seed=0, images="lazy",
                     image_size=64, num_proc=1)
    return list(load_split(domain, str(folder), split="train", images=False))


def load_settings(model: Model) -> list[Setting]:
    import yaml

    from data_gen.prompts import build_prompt
    from sft_warmup.demonstrations import make_demonstration

    settings = []
    for domain in ("shell", "chess"):
        rows = _rows(domain)
        traces = [gemma_tokens(make_demonstration(row, domain)) for row in rows]
        for modality in ("text", "image"):
            config = yaml.safe_load((ROOT / "configs" / f"grpo_{domain}_{modality}.yaml").read_text())
            texts = []
            for row in rows:
                prompt = build_prompt(row, domain, modality=modality)["prompt"]
                texts.append("".join(part.get("text", "") for message in prompt for part in message["content"]))
            images = 10 if modality == "image" else 0
            prompt_tokens = (round(sum(map(gemma_tokens, texts)) / len(texts)) + CHAT_TEMPLATE_TOKENS
                             + images * (model.image_tokens + IMAGE_WRAPPER_TOKENS))
            settings.append(Setting(
                name=f"{domain} {modality}", domain=domain, modality=modality,
                per_device=config["per_device_train_batch_size"], accumulation=config["gradient_accumulation_steps"],
                num_generations=config["num_generations"], max_completion=config["max_completion_length"],
                eval_every=config["eval_every_steps"], eval_examples=config["eval_num_examples"],
                eval_max_new_tokens=config["eval_max_new_tokens"], eval_batch=config["eval_batch_size"],
                prompt_tokens=prompt_tokens, trace_tokens=round(sum(traces) / len(traces)), images=images))
    return settings


# -- memory -----------------------------------------------------------------------------------------------------
def memory(model: Model, s: Setting) -> dict[str, float]:
    """Bytes of each resident or peak quantity of one GRPO run (full fine-tuning, float32 master weights)."""
    image = s.modality == "image"
    stepped = model.total if image else model.total - model.vision  # a text run gives the vision tower no gradient
    sequence = s.prompt_tokens + s.max_completion
    tokens = s.per_device * sequence  # one micro-batch
    found = {
        "weights (float32 master)": 4 * model.total,
        "gradients (float32)": 4 * stepped,
        "Adafactor state": 4 * (model.adafactor_floats_image if image else model.adafactor_floats_text),
        "reference model (bfloat16)": 2 * model.total,
        # autocast keeps a bfloat16 copy of each weight it casts while its region is open: one pass's worth
        "bfloat16 weight copies (autocast)": 2 * (model.total if image else model.language),
        # checkpointing: each layer's input (float32 residual stream) for the micro-batch, plus one layer's
        # recomputed intermediates (the MLP's gate and up projections and their product, bfloat16)
        "activations (one micro-batch)": (4 * tokens * model.hidden * model.layers
                                          + 3 * 2 * tokens * model.intermediate),
        # TRL's fused LM head: [4096 tokens, 32768 vocabulary entries] tiles of logits, float32, and their gradient
        "log-prob tiles": 2 * 4 * 4096 * 32768,
    }
    if image:
        vision_tokens = s.per_device * s.images * model.patches
        found["activations (one micro-batch)"] += (4 * vision_tokens * model.vision_hidden * model.vision_layers
                                                   + 3 * 2 * vision_tokens * model.vision_intermediate)
    generation = {
        "KV cache (HF generate)": s.completions * kv_bytes(model, sequence),
        # the whole prompt's cache before the sliding layers drop all but their window, and one vision layer
        # over every image of the batch (bfloat16 MLP input, intermediate and activation, no gradient)
        "prefill": (s.completions * s.prompt_tokens * model.layers * model.kv_bytes_full_layer
                    + (2 * s.completions * s.images * model.patches * (2 * model.vision_intermediate
                                                                       + model.vision_hidden) if image else 0)),
    }
    resident = found["weights (float32 master)"] + found["Adafactor state"] + found["reference model (bfloat16)"]
    training_peak = resident + sum(v for k, v in found.items() if k not in (
        "weights (float32 master)", "Adafactor state", "reference model (bfloat16)"))
    generation_peak = (resident + found["bfloat16 weight copies (autocast)"] + generation["KV cache (HF generate)"]
                       + generation["prefill"])  # gradients are freed (set to None) before the next generation
    overhead = ASSUMPTIONS["allocator_overhead"]
    peak = overhead * max(training_peak, generation_peak)
    # colocated vLLM in sleep mode (the configs): its share is held while it generates, given back for training
    vllm_reserved = vllm_share(s) * ASSUMPTIONS["gpu_memory_bytes"]
    return {**found, **generation, "training peak": overhead * training_peak,
            "generation peak": overhead * generation_peak, "peak, HF generation": peak,
            "vLLM colocated (its share)": vllm_reserved,
            "peak, vLLM colocated, sleep mode": max(overhead * training_peak, overhead * resident + vllm_reserved)}


def vllm_share(s: Setting) -> float:
    import yaml

    config = yaml.safe_load((ROOT / "configs" / f"grpo_{s.domain}_{s.modality}.yaml").read_text())
    return config["vllm_gpu_memory_utilization"]


# -- time -------------------------------------------------------------------------------------------------------
def _training_flops(model: Model, s: Setting, tokens_per_sequence: int, sequences: int, passes: float) -> float:
    """`passes` forward-pass equivalents (policy forward + backward + recompute = 4, a reference forward = 1)."""
    language = 2 * model.language * tokens_per_sequence * sequences
    attention = 4 * model.layers * (tokens_per_sequence ** 2) * 2048 * sequences / 2  # causal: half the scores
    vision = 0.0
    if s.images:
        per_image = 2 * model.vision * model.patches + 4 * model.vision_layers * model.patches ** 2 * model.vision_hidden
        vision = per_image * s.images * sequences
    return passes * (language + attention + vision)


def _flops_seconds(flops: float) -> float:
    return flops / (ASSUMPTIONS["bf16_peak_flops"] * ASSUMPTIONS["training_mfu"])


def decode_step_seconds(model: Model, batch: int, length: int, vllm: bool) -> float:
    """Memory-bound decoding: HF with float32 master weights under autocast reads them and writes and reads their
    bfloat16 copies each step (4 + 2 + 2 bytes per weight); vLLM holds bfloat16 weights (2 bytes)."""
    weight_bytes = (2 if vllm else 8) * model.language
    cache = batch * kv_bytes(model, length) / 2  # on average half the final length is cached
    overhead = ASSUMPTIONS["vllm_step_overhead_s"] if vllm else ASSUMPTIONS["hf_step_overhead_s"]
    return overhead + (weight_bytes + cache) / ASSUMPTIONS["hbm_bytes_per_second"]


def step_seconds(model: Model, s: Setting, vllm: bool) -> dict[str, float]:
    """One GRPO optimizer step at max_completion_length (the bound: a batch decodes until its longest completion
    stops, and a sampled group of 64 usually holds one that runs to the limit)."""
    sequence = s.prompt_tokens + s.max_completion
    prefill = _flops_seconds(_training_flops(model, s, s.prompt_tokens, s.completions, 1.0))
    decoding = s.max_completion * decode_step_seconds(model, s.completions, sequence, vllm)
    passes = 4 + 1 + (1 if vllm else 0)  # policy, reference, and with vLLM the importance-sampling log-probs
    training = _flops_seconds(_training_flops(model, s, sequence, s.completions, passes))
    found = {"generation": prefill + decoding, "training": training}
    if vllm:
        found["weight sync and wake-up"] = ASSUMPTIONS["vllm_weight_sync_s"] + ASSUMPTIONS["vllm_wake_s"]
    found["step"] = sum(found.values())
    return found


def greedy_seconds(model: Model, examples: int, batch: int, prompt: int, images: int, length: int,
                   vllm: bool) -> float:
    """Greedy decoding of `examples` prompts in batches (the callback and the final evaluation)."""
    batches = math.ceil(examples / batch)
    probe = Setting("", "", "image" if images else "text", batch, 1, 1, length, 1, 1, 1, batch, prompt, 0, images)
    prefill = _flops_seconds(_training_flops(model, probe, prompt, batch, 1.0))
    return batches * (prefill + length * decode_step_seconds(model, batch, prompt + length, vllm))


def run_hours(model: Model, s: Setting, by_name: dict, vllm: bool) -> dict[str, float]:
    """GPU hours of one Table 6.9 row trained in `s`'s modality: SFT warm-up, GRPO with its callback, the final
    evaluation (500 test examples in each modality)."""
    greedy_length = round(s.trace_tokens * ASSUMPTIONS["greedy_batch_length"])
    text, image = by_name[f"{s.domain} text"], by_name[f"{s.domain} image"]
    # SFT: 1,000 demonstrations x 2 epochs, LoRA on a frozen base: forward, activation gradients, recompute (3
    # passes) through the language model; the frozen vision tower runs forward only
    sft_sequence = s.prompt_tokens + s.trace_tokens
    sft_probe = Setting("", "", "text", 1, 1, 1, 0, 1, 1, 1, 1, sft_sequence, 0, 0)
    sft = 2000 * (_flops_seconds(_training_flops(model, sft_probe, sft_sequence, 1, 3))
                  + (_flops_seconds(s.images * 2 * model.vision * model.patches) if s.images else 0))
    grpo = s.steps * step_seconds(model, s, vllm)["step"]
    evaluations = s.steps // s.eval_every + 1
    callback = evaluations * sum(greedy_seconds(model, s.eval_examples, s.eval_batch, t.prompt_tokens, t.images,
                                                min(greedy_length, s.eval_max_new_tokens), False)
                                 for t in (text, image))  # the callback decodes with HF generate
    final = sum(greedy_seconds(model, 500, 16, t.prompt_tokens, t.images, greedy_length, vllm) for t in (text, image))
    found = {"SFT warm-up": sft / 3600, "GRPO": grpo / 3600, "callback": callback / 3600, "final evaluation":
             final / 3600}
    found["total"] = sum(found.values())
    return found


def base_hours(model: Model, by_name: dict, domain: str, vllm: bool) -> float:
    text, image = by_name[f"{domain} text"], by_name[f"{domain} image"]
    length = round(max(text.trace_tokens, 1) * ASSUMPTIONS["greedy_batch_length"])
    return sum(greedy_seconds(model, 500, 16, t.prompt_tokens, t.images, length, vllm) for t in (text, image)) / 3600


def _gb(value: float) -> str:
    return f"{value / GB:.1f}" if value >= 0.1 * GB else f"{value / GB:.2f}"


# -- the report -------------------------------------------------------------------------------------------------
def report() -> str:
    model = load_model()
    settings = load_settings(model)
    by_name = {s.name: s for s in settings}
    a = ASSUMPTIONS
    out = ["**Estimates, not measurements** (`python bench/gpu_estimate.py`; no GPU was used). Assumed: "
           f"{a['gpu']}; training passes at {a['training_mfu']:.0%} of its {a['bf16_peak_flops'] / 1e12:.0f} TFLOPS "
           f"bf16 peak; decoding memory-bound at {a['hbm_bytes_per_second'] / 1e12:.1f} TB/s plus "
           f"{a['hf_step_overhead_s'] * 1000:.0f} ms per HF `generate` step ({a['vllm_step_overhead_s'] * 1000:.0f} ms "
           f"per vLLM step); vLLM weight sync {a['vllm_weight_sync_s']:.0f} s and wake-up {a['vllm_wake_s']:.0f} s "
           f"per step; a greedy batch runs {a['greedy_batch_length']}x the typical trace; "
           f"{a['allocator_overhead'] - 1:.0%} allocator overhead on the counted tensors.", "",
           f"Gemma 3 4B IT: {model.total:,} parameters (language model {model.language:,}, vision tower "
           f"{model.vision:,}, projector {model.projector:,}); KV cache "
           f"{model.kv_bytes_full_layer * model.layers / 1024:.0f} KiB per token in bfloat16 ({model.layers} layers "
           f"x 4 KV heads x 256 x K,V x 2 bytes), {model.layers - model.full_layers} of the layers keeping only the "
           f"last {model.sliding_window} tokens; {model.image_tokens} tokens per image "
           f"({model.patches} patches in the vision tower).", "",
           "| setting | prompt tokens | trace tokens (est.) | max completion | completions / step | steps (10,000 "
           "prompts) |", "|---|---|---|---|---|---|"]
    for s in settings:
        out.append(f"| {s.name} | {s.prompt_tokens:,} | {s.trace_tokens} | {s.max_completion} | {s.completions} "
                   f"({s.prompts_per_step} prompts x {s.num_generations}) | {s.steps:,} |")
    rows = list(memory(model, settings[0]))
    out += ["", "Memory, GB (1e9 bytes), one GPU, full fine-tuning as configured:", "",
            "| | " + " | ".join(s.name for s in settings) + " |", "|---|" + "---|" * len(settings)]
    tables = [memory(model, s) for s in settings]
    for row in rows:
        out.append(f"| {row} | " + " | ".join(_gb(t[row]) for t in tables) + " |")
    out += ["", "Time of one GRPO step, seconds, at max_completion_length:", "",
            "| | " + " | ".join(s.name for s in settings) + " |", "|---|" + "---|" * len(settings)]
    for vllm in (False, True):
        steps = [step_seconds(model, s, vllm) for s in settings]
        for part in steps[0]:
            label = f"{'vLLM' if vllm else 'HF'}: {part}"
            out.append(f"| {label} | " + " | ".join(f"{step[part]:.1f}" for step in steps) + " |")
    out += ["", "GPU hours to reproduce each row of Table 6.9 (one H100; SFT warm-up + GRPO for 10,000 prompts + the "
            "cross-modal callback + the final 500-example evaluation in both modalities):", "",
            "| Table 6.9 row | HF generation | with vLLM | of which GRPO (HF / vLLM) |", "|---|---|---|---|"]
    for domain in ("shell", "chess"):
        label = "SHELL GAME" if domain == "shell" else "CHESS"
        out.append(f"| {label} Gemma 3 4B IT (base): evaluation only | {base_hours(model, by_name, domain, False):.1f}"
                   f" | {base_hours(model, by_name, domain, True):.1f} | - |")
        for modality in ("text", "image"):
            s = by_name[f"{domain} {modality}"]
            hf, fast = run_hours(model, s, by_name, False), run_hours(model, s, by_name, True)
            out.append(f"| {label} + GRPO {modality.upper()} | {hf['total']:.0f} | {fast['total']:.0f} | "
                       f"{hf['GRPO']:.0f} / {fast['GRPO']:.0f} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    print(report())
    return 0


if __name__ == "__main__":
    sys.exit(main())
