"""Do the paper's runs fit and run on this GPU, and how fast? One command, nothing downloaded.

    python bench/gpu_check.py --output-dir runs/gpu_check                   # Gemma 3 4B IT's architecture, one GPU
    python bench/gpu_check.py --scale tiny --output-dir runs/gpu_check_tiny # the same phases, tiny model, CPU
    python bench/gpu_check.py --scale tiny --processes 2 --strategy fsdp --output-dir runs/gpu_check_fsdp

The model has random weights and Gemma 3 4B IT's real architecture (models/architectures/gemma-3-4b-it.json: 4.3B
parameters, 896 px images of 256 tokens), with a locally trained tokenizer padded to the real vocabulary. Phases,
each recorded whether it passes or fails:
- build: the model folders (the full model, and one cut to 2 layers at the real widths for the saves) and data;
- vision_10, vision_40, vision_160: the vision tower on one generation batch's images (1, 4, 16 prompts of 10);
- generate_text, generate_image: HF `generate` for one GRPO generation batch (64 text / 16 image completions);
- grpo_shell_text, grpo_shell_image: one GRPO step of the paper configs as written (Table 6.2 batch, float32
  master weights under bf16 autocast, Adafactor, the bfloat16 reference model), split into generation and training;
- sft_lora: one step of the paper's SFT config (shell image, LoRA) on the full model, saved and loaded back;
- sft_full, grpo_full, grpo_lora: one step each on the 2-layer model (so the check does not spend minutes
  writing 17 GB), saved and loaded back.
A random model never stops generating: completions are capped (`--completion-cap`, 256), the cap is recorded, and
the GRPO step time is extrapolated to the config's max_completion_length (decoding time in proportion to the
tokens decoded, training time to the sequence length). `weights_changed_fraction` is read off the SFT phases: GRPO
from random weights earns no reward, so its advantages and gradients are zero.

`--processes N --strategy ddp|fsdp` runs the training phases on N processes (torchrun; gloo on CPU). Writes
DIR/gpu_check.json (one record per phase) and DIR/gpu_check.md; exits 1 when a phase failed.
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from common.cli import add_output_dir  # noqa: E402
from common.files import write_atomic  # noqa: E402

ARCHITECTURE = "gemma-3-4b-it"
VISION_COUNTS = (10, 40, 160)
TRAINING_PHASES = ("grpo_shell_text", "grpo_shell_image", "sft_lora", "sft_full", "grpo_full", "grpo_lora")
PHASES = ("build", *(f"vision_{n}" for n in VISION_COUNTS), "generate_text", "generate_image", *TRAINING_PHASES)
WORKER_RECORDS = "worker_records.json"
WORKER_TIMEOUT = {"full": 1800, "tiny": 300}  # seconds for all training phases on several processes
logger = logging.getLogger("gpu_check")


@dataclass(frozen=True)
class Scale:
    image_size: int            # rendered action images (the processor resizes to the model's own size)
    completion_cap: int
    text_completions: int      # completions per GRPO optimizer step (Table 6.2: 4 x 16 text, 1 x 16 image)
    image_completions: int
    sft_accumulation: int      # the SFT config's 4 x 4; the tiny scale takes one micro-batch
    train_rows: int


SCALES = {
    "full": Scale(image_size=448, completion_cap=256, text_completions=64, image_completions=16, sft_accumulation=4,
                  train_rows=64),
    "tiny": Scale(image_size=112, completion_cap=8, text_completions=8, image_completions=8, sft_accumulation=1,
                  train_rows=32),
}


# -- measuring --------------------------------------------------------------------------------------------------
def _device() -> torch.device:
    if torch.cuda.is_available():
        return torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0)))
    return torch.device("cpu")


def _sync() -> None:
    if torch.cuda.is_available():
        torch.cuda.synchronize()


def _reset_memory() -> None:
    gc.collect()
    if torch.cuda.is_available():
        torch.cuda.empty_cache()
        torch.cuda.reset_peak_memory_stats()


def _peak_memory() -> int | None:
    return torch.cuda.max_memory_allocated() if torch.cuda.is_available() else None  # CUDA only


def _autocast():
    return torch.autocast(_device().type, dtype=torch.bfloat16)


def run_phase(name: str, action, world_size: int, log) -> dict:
    """Run one phase; a failure is recorded (error: its first line; the traceback goes to the log)."""
    _reset_memory()
    start = time.perf_counter()
    found, error = {}, None
    try:
        found = action() or {}
    except Exception as failure:  # noqa: BLE001 - every failure is a finding of the check
        error = f"{type(failure).__name__}: {str(failure).strip().splitlines()[0] if str(failure).strip() else ''}"
        log.write(f"--- {name}\n{traceback.format_exc()}\n")
        log.flush()
    _sync()
    record = {"phase": name, "ok": error is None, "seconds": round(time.perf_counter() - start, 3),
              "generation_seconds": found.pop("generation_seconds", None), "peak_memory_bytes": _peak_memory(),
              "weights_changed_fraction": found.pop("weights_changed_fraction", None), "error": error,
              "world_size": world_size, "details": found}
    _reset_memory()
    return record


# -- inputs -----------------------------------------------------------------------------------------------------
class Inputs:
    """Folders of one check: the models, the shell dataset, the phases' outputs."""

    def __init__(self, output: Path, scale: str, work: Path | None = None):
        self.output, self.scale = output, scale
        self.work = work or output / "work"
        self.data = self.work / "data" / "shell"
        self.model = self.work / ("model" if scale == "full" else "tiny")
        self.small_model = self.work / "model-2-layers" if scale == "full" else self.model

    def complete(self) -> bool:
        from models.full_size import COMPLETE_MARKER
        from models.tiny import COMPLETE_MARKER as TINY_MARKER

        markers = [self.model / (COMPLETE_MARKER if self.scale == "full" else TINY_MARKER),
                   self.small_model / (COMPLETE_MARKER if self.scale == "full" else TINY_MARKER)]
        return all(marker.is_file() for marker in markers) and (self.data / "data_gen.json").is_file()

    def build(self) -> dict:
        from data_gen.generate import generate_dataset

        settings = SCALES[self.scale]
        if self.scale == "full":
            from models.full_size import build_full_size_model

            device = "cuda" if torch.cuda.is_available() else "cpu"
            build_full_size_model(self.model, ARCHITECTURE, device=device)
            build_full_size_model(self.small_model, ARCHITECTURE, num_layers=2, device=device)
        else:
            from models.tiny import build_tiny_model

            build_tiny_model(self.model, family="gemma3", size="test")
        if not (self.data / "data_gen.json").is_file():
            shutil.rmtree(self.data, ignore_errors=True)
            self.data.parent.mkdir(parents=True, exist_ok=True)
            generate_dataset("shell", self.data, train=settings.train_rows, validation=16, test=16, num_actions=10,
                             seed=0, images="lazy", image_size=settings.image_size, num_proc=1)
        return {"model": str(self.model), "parameters": _parameters(self.model)}

    def prompts(self, modality: str, count: int) -> list[dict]:
        from data_gen.loader import load_split
        from data_gen.prompts import build_prompt

        rows = load_split("shell", str(self.data), split="train", images=modality != "text",
                          image_size=SCALES[self.scale].image_size)
        return [build_prompt(rows[i], "shell", modality=modality) for i in range(count)]


def _parameters(folder: Path) -> int:
    """Parameters stored in a model folder, read off the safetensors headers."""
    import math

    from safetensors import safe_open

    total = 0
    for path in folder.glob("*.safetensors"):
        with safe_open(str(path), framework="pt") as handle:
            total += sum(math.prod(handle.get_slice(key).get_shape()) for key in handle.keys())
    return total


# -- the inference phases -----------------------------------------------------------------------------------------
class InferencePhases:
    """Vision tower and generation on one loaded model, in the GRPO configs' precision: float32 weights, bfloat16
    compute."""

    def __init__(self, inputs: Inputs):
        self.inputs = inputs
        self._loaded = None

    def loaded(self):
        if self._loaded is None:
            from models.loading import load_model_and_processor

            model, processor = load_model_and_processor(str(self.inputs.model), dtype="float32",
                                                        attn_implementation="sdpa")
            self._loaded = model.to(_device()).eval(), processor
        return self._loaded

    def vision(self, count: int) -> dict:
        model, processor = self.loaded()
        images = [image for prompt in self.inputs.prompts("image", (count + 9) // 10) for image in prompt["images"]]
        pixels = processor.image_processor(images[:count], return_tensors="pt")["pixel_values"].to(_device())
        with torch.no_grad(), _autocast():
            model.model.get_image_features(pixel_values=pixels[:1])  # warm-up: kernels, allocator
            _reset_memory()
            _sync()
            start = time.perf_counter()
            features = model.model.get_image_features(pixel_values=pixels)
            _sync()
        features = getattr(features, "pooler_output", features)
        return {"images": count, "image_pixels": list(pixels.shape[-2:]), "vision_seconds": time.perf_counter() - start,
                "image_tokens": int(features.shape[0] * features.shape[1]) if features.dim() == 3 else None,
                "attention": model.config.vision_config._attn_implementation}

    def generate(self, modality: str) -> dict:
        model, processor = self.loaded()
        settings = SCALES[self.inputs.scale]
        completions = settings.text_completions if modality == "text" else settings.image_completions
        prompts = self.inputs.prompts(modality, completions // 8)
        texts = [processor.apply_chat_template(p["prompt"], add_generation_prompt=True, tokenize=False)
                 for p in prompts for _ in range(8)]
        images = [p["images"] for p in prompts for _ in range(8)] if modality != "text" else None
        processor.tokenizer.padding_side = "left"
        batch = processor(text=texts, images=images, padding=True, return_tensors="pt").to(_device())
        cap = settings.completion_cap
        with torch.no_grad(), _autocast():
            _sync()
            start = time.perf_counter()
            output = model.generate(**batch, do_sample=True, temperature=1.0, top_k=0, top_p=1.0,
                                    max_new_tokens=cap, min_new_tokens=cap)
            _sync()
        seconds = time.perf_counter() - start
        generated = (output.shape[1] - batch["input_ids"].shape[1]) * output.shape[0]
        return {"generation_seconds": seconds, "completions": output.shape[0], "completion_cap": cap,
                "prompt_tokens": int(batch["attention_mask"].sum(dim=1).float().mean()),
                "tokens_per_second": generated / seconds}

    def close(self) -> None:
        self._loaded = None


# -- the training phases ------------------------------------------------------------------------------------------
def _config_file(name: str, strategy: str, output: Path) -> str:
    """The paper config itself, or a copy that adds the FSDP2 settings (fsdp is a YAML-only setting here). Every
    rank writes the copy while the others may be reading it, so it is replaced in one step, never truncated."""
    path = ROOT / "configs" / f"{name}.yaml"
    if strategy != "fsdp":
        return str(path)
    derived = output / "configs" / f"{name}_fsdp.yaml"
    derived.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(derived, path.read_text() + "\n# bench/gpu_check.py --strategy fsdp\nfsdp: true\nfsdp_config:\n"
                 "  version: 2\n")
    return str(derived)


def _changed_fraction(trainer) -> float | None:
    values = [entry["weights/changed_fraction"] for entry in trainer.state.log_history
              if "weights/changed_fraction" in entry]
    return values[-1] if values else None


def _time_generation(trainer) -> list[float]:
    """Seconds spent in the policy's `generate` (TRL calls it through the unwrapped model), accumulated."""
    model = trainer.model
    inner = model.get_base_model() if hasattr(model, "get_base_model") else model
    original, spent = inner.generate, [0.0]

    def timed(*args, **kwargs):
        _sync()
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            _sync()
            spent[0] += time.perf_counter() - start

    inner.generate = timed
    return spent


def _loads_back(folder: Path) -> dict:
    from accelerate import PartialState

    if not PartialState().is_main_process:
        return {}
    from models.loading import load_model_and_processor

    model, _ = load_model_and_processor(str(folder), device_map={"": str(_device())})
    saved = sum(path.stat().st_size for path in folder.glob("*.safetensors"))
    return {"saved_bytes": saved, "loaded_back": True, "loaded_parameters": sum(p.numel() for p in model.parameters()),
            "adapter_saved": (folder / "adapter" / "adapter_config.json").is_file()}


class TrainingPhases:
    def __init__(self, inputs: Inputs, processes: int, strategy: str):
        self.inputs, self.processes, self.strategy = inputs, processes, strategy
        self.settings = SCALES[inputs.scale]

    def _out(self, phase: str) -> Path:
        return self.inputs.output / "runs" / phase  # emptied by main() before the phases run

    def _common(self, phase: str) -> list[str]:
        args = ["--output_dir", str(self._out(phase)), "--overwrite_output_dir", "true", "--report_to", "none",
                "--logging_steps", "1", "--max_steps", "1", "--dataset_path", str(self.inputs.data),
                "--image_size", str(self.settings.image_size)]
        return args + (["--use_cpu", "true"] if not torch.cuda.is_available() else [])

    def _grpo_args(self, phase: str, modality: str, model: Path, *extra: str) -> list[str]:
        completions = self.settings.text_completions if modality == "text" else self.settings.image_completions
        per_device = 4 if modality == "text" else 1  # Table 6.2
        accumulation = completions // (per_device * self.processes)
        return ["--config", _config_file(f"grpo_shell_{modality}", self.strategy, self.inputs.output),
                *self._common(phase), "--model_name_or_path", str(model),
                "--num_train_trajectories", str(self.settings.train_rows), "--cross_modal_eval", "false",
                "--save_strategy", "no", "--max_completion_length", str(self.settings.completion_cap),
                "--gradient_accumulation_steps", str(max(1, accumulation)), "--effective_batch_size",
                str(max(1, accumulation) * per_device * self.processes), *extra]

    def grpo_step(self, modality: str) -> dict:
        """The paper config as written but for the capped completions; no final save (17 GB)."""
        from grpo import train as grpo

        phase = f"grpo_shell_{modality}"
        script_args, training_args, model_args = grpo.parse_args(self._grpo_args(phase, modality, self.inputs.model))
        max_length = grpo.parse_args(["--config", str(ROOT / "configs" / f"{phase}.yaml"),
                                      *self._common(phase)])[1].max_completion_length
        trainer, _, _ = grpo.prepare(script_args, training_args, model_args)
        spent = _time_generation(trainer)
        trainer.train()
        total = trainer.state.log_history[-1].get("train_runtime") or 0.0
        found = {"generation_seconds": spent[0], "train_step_seconds": total,
                 "completions": training_args.generation_batch_size, "completion_cap": self.settings.completion_cap,
                 "max_completion_length": max_length, "dtype": str(next(trainer.model.parameters()).dtype),
                 "reference_dtype": str(trainer.ref_model.dtype) if trainer.ref_model is not None else None,
                 "optimizer": type(trainer.optimizer.optimizer).__name__,
                 "distributed": trainer.accelerator.distributed_type.value,
                 "weights_changed_fraction": _changed_fraction(trainer)}
        found["prompt_tokens"] = _prompt_tokens(trainer.processing_class, self.inputs.prompts(modality, 1)[0])
        found["extrapolated_seconds"] = extrapolate(found)
        del trainer
        return found

    def grpo_saved(self, use_peft: bool) -> dict:
        from grpo import train as grpo

        phase = "grpo_lora" if use_peft else "grpo_full"
        argv = self._grpo_args(phase, "text", self.inputs.small_model, "--use_peft", str(use_peft).lower())
        script_args, training_args, model_args = grpo.parse_args(argv)
        prepared = grpo.prepare(script_args, training_args, model_args)
        spent = _time_generation(prepared[0])
        grpo.train(script_args, training_args, model_args, prepared)
        found = {"generation_seconds": spent[0], "weights_changed_fraction": _changed_fraction(prepared[0]),
                 "distributed": prepared[0].accelerator.distributed_type.value,
                 "optimizer": type(prepared[0].optimizer.optimizer).__name__}
        del prepared
        return {**found, **_loads_back(self._out(phase))}

    def sft(self, use_peft: bool) -> dict:
        from sft_warmup import train as sft

        phase = "sft_lora" if use_peft else "sft_full"
        model = self.inputs.model if use_peft else self.inputs.small_model
        accumulation = max(1, self.settings.sft_accumulation // self.processes)
        argv = ["--config", _config_file("sft_gemma3_4b_shell_image", self.strategy, self.inputs.output),
                *self._common(phase), "--model_name_or_path", str(model), "--generate_data_if_missing", "false",
                "--num_demonstrations", str(4 * accumulation * self.processes),
                "--gradient_accumulation_steps", str(accumulation),
                # the one step at the config's rate, not at its warm-up's first (zero) one
                "--lr_scheduler_type", "constant", "--warmup_steps", "0"]
        if not use_peft:  # full fine-tuning keeps float32 master weights (bf16 compute on a GPU)
            argv += ["--use_peft", "false", "--dtype", "float32"]
        script_args, training_args, model_args = sft.parse_args(argv)
        prepared = sft.prepare(script_args, training_args, model_args)
        trainable = sorted({str(p.dtype) for p in prepared[0].model.parameters() if p.requires_grad})
        sft.train(script_args, training_args, model_args, prepared)
        found = {"weights_changed_fraction": _changed_fraction(prepared[0]), "trainable_dtype": ", ".join(trainable),
                 "distributed": prepared[0].accelerator.distributed_type.value}
        del prepared
        return {**found, **_loads_back(self._out(phase))}

    def actions(self) -> dict:
        return {"grpo_shell_text": lambda: self.grpo_step("text"), "grpo_shell_image": lambda: self.grpo_step("image"),
                "sft_lora": lambda: self.sft(True), "sft_full": lambda: self.sft(False),
                "grpo_full": lambda: self.grpo_saved(False), "grpo_lora": lambda: self.grpo_saved(True)}


def _prompt_tokens(processor, prompt: dict) -> int:
    text = processor.apply_chat_template(prompt["prompt"], add_generation_prompt=True, tokenize=False)
    batch = processor(text=[text], images=[prompt["images"]] if prompt.get("images") else None, return_tensors="pt")
    return int(batch["input_ids"].shape[1])


def extrapolate(found: dict) -> float | None:
    """A GRPO step at the config's max_completion_length from one at the cap: decoding time grows with the tokens
    decoded, the training passes with the sequence length (prompt + completion)."""
    generation, total = found.get("generation_seconds"), found.get("train_step_seconds")
    cap, length, prompt = found.get("completion_cap"), found.get("max_completion_length"), found.get("prompt_tokens")
    if None in (generation, total, cap, length, prompt) or cap <= 0:
        return None
    training = max(0.0, total - generation)
    return generation * length / cap + training * (prompt + length) / (prompt + cap)


# -- the report ---------------------------------------------------------------------------------------------------
def _size(count: int) -> str:
    return f"{count / 2**30:.1f} GiB" if count >= 2**30 else f"{count / 2**20:.1f} MiB"


def _gib(value) -> str:
    return "" if value is None else f"{value / 2**30:.1f}"


def _notes(record: dict) -> str:
    d = record["details"]
    notes = []
    if "images" in d:
        notes.append(f"{d['images']} images of {d['image_pixels'][0]} px, vision tower {d['vision_seconds']:.2f} s "
                     f"({d['attention']})")
    if "tokens_per_second" in d:
        notes.append(f"{d['completions']} completions x {d['completion_cap']} tokens, prompt {d['prompt_tokens']} "
                     f"tokens: {d['tokens_per_second']:,.0f} tokens/s")
    if "extrapolated_seconds" in d:
        notes.append(f"{d['completions']} completions capped at {d['completion_cap']} tokens (prompt "
                     f"{d['prompt_tokens']}); step at max_completion_length {d['max_completion_length']}: "
                     f"{d['extrapolated_seconds']:.1f} s (extrapolated); {d['dtype']} weights, "
                     f"{d['optimizer']}, reference {d['reference_dtype']}")
    if d.get("loaded_back"):
        notes.append(f"saved {_size(d['saved_bytes'])}, loaded back"
                     + (", adapter saved" if d.get("adapter_saved") else ""))
    if record["error"]:
        notes.append(record["error"])
    return "; ".join(notes)


def markdown(records: list[dict], header: str) -> str:
    lines = [header, "", "| phase | ok | seconds | generation s | peak GPU memory GiB | weights changed | processes "
             "| notes |", "|---|---|---|---|---|---|---|---|"]
    for r in records:
        changed = "" if r["weights_changed_fraction"] is None else f"{r['weights_changed_fraction']:.3f}"
        generation = "" if r["generation_seconds"] is None else f"{r['generation_seconds']:.2f}"
        lines.append(f"| {r['phase']} | {'yes' if r['ok'] else 'NO'} | {r['seconds']:.1f} | {generation} | "
                     f"{_gib(r['peak_memory_bytes'])} | {changed} | {r['world_size']} | {_notes(r)} |")
    return "\n".join(lines) + "\n"


def _device_name() -> str:
    if torch.cuda.is_available():
        return f"{torch.cuda.get_device_name(0)} ({torch.cuda.get_device_properties(0).total_memory / 2**30:.0f} GiB)"
    return "CPU"


# -- running ------------------------------------------------------------------------------------------------------
def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_output_dir(parser, default="runs/gpu_check", help="folder for gpu_check.json and gpu_check.md")
    parser.add_argument("--scale", choices=sorted(SCALES), default="full",
                        help="full: Gemma 3 4B IT's architecture (a GPU); tiny: the tiny test model (CPU)")
    parser.add_argument("--processes", type=int, default=1, help="processes for the training phases (torchrun)")
    parser.add_argument("--strategy", choices=("ddp", "fsdp"), default="ddp", help="with --processes > 1")
    parser.add_argument("--completion-cap", type=int, default=None, help="tokens per completion (full: 256)")
    parser.add_argument("--phases", nargs="+", choices=PHASES, default=None, help="a subset, in the usual order")
    parser.add_argument("--work", default=None,
                        help="folder of the built model and data, reused when complete (default: OUTPUT/work)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.processes < 1:
        parser.error("--processes must be at least 1")
    if args.strategy == "fsdp" and args.processes < 2:
        parser.error("--strategy fsdp needs --processes 2 or more")
    if args.scale == "full" and not torch.cuda.is_available():
        parser.error("--scale full builds a 4B model: it needs a GPU (use --scale tiny on CPU)")
    if args.completion_cap is not None:
        if args.completion_cap < 1:
            parser.error("--completion-cap must be at least 1")
        SCALES[args.scale] = SCALES[args.scale].__class__(**{**SCALES[args.scale].__dict__,
                                                             "completion_cap": args.completion_cap})
    return args


def _training_in_workers(args, phases: list[str]) -> list[dict]:
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", str(args.processes),
               str(Path(__file__).resolve()), "--worker", "--output-dir", args.output_dir, "--scale", args.scale,
               "--processes", str(args.processes), "--strategy", args.strategy,
               "--completion-cap", str(SCALES[args.scale].completion_cap), "--phases", *phases]
    if args.work:
        command += ["--work", args.work]
    # its own process group, so that a hang (a collective one process never joins) is ended whole
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        _, stderr = process.communicate(timeout=WORKER_TIMEOUT[args.scale])
        ended = f"exit code {process.returncode}"
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        _, stderr = process.communicate()
        ended = f"no result after {WORKER_TIMEOUT[args.scale]} s (a hang)"
    path = Path(args.output_dir) / WORKER_RECORDS
    records = json.loads(path.read_text()) if path.is_file() else []
    done = {r["phase"] for r in records}
    last = (stderr.strip().splitlines() or [""])[-1]
    with open(Path(args.output_dir) / "gpu_check.log", "a") as log:
        log.write(f"--- torchrun workers ({ended})\n{stderr[-20000:]}\n")
    for phase in phases:  # a phase the workers never reported: the processes died or hung in it
        if phase not in done:
            records.append({"phase": phase, "ok": False, "seconds": 0.0, "generation_seconds": None,
                            "peak_memory_bytes": None, "weights_changed_fraction": None,
                            "error": f"workers ended with {ended}: {last}", "world_size": args.processes,
                            "details": {}})
    return records


def main(argv=None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    output = Path(args.output_dir)
    output.mkdir(parents=True, exist_ok=True)
    inputs = Inputs(output, args.scale, Path(args.work) if args.work else None)
    phases = [p for p in PHASES if args.phases is None or p in args.phases]
    log = open(output / "gpu_check.log", "a")

    if args.worker:  # one of the torchrun processes: the training phases only
        from accelerate import PartialState

        training = TrainingPhases(inputs, args.processes, args.strategy).actions()
        records = [run_phase(p, training[p], args.processes, log) for p in phases if p in training]
        if PartialState().is_main_process:
            (output / WORKER_RECORDS).write_text(json.dumps(records, indent=1))
        from training.distributed import end_processes

        end_processes()
        return 0

    (output / WORKER_RECORDS).unlink(missing_ok=True)
    shutil.rmtree(output / "runs", ignore_errors=True)  # the phases' run folders, made afresh
    records = []
    if "build" in phases or not inputs.complete():
        records.append(run_phase("build", inputs.build, 1, log))
    inference = InferencePhases(inputs)
    for count in VISION_COUNTS:
        if f"vision_{count}" in phases:
            records.append(run_phase(f"vision_{count}", lambda count=count: inference.vision(count), 1, log))
    for modality in ("text", "image"):
        if f"generate_{modality}" in phases:
            records.append(run_phase(f"generate_{modality}", lambda m=modality: inference.generate(m), 1, log))
    inference.close()
    training_phases = [p for p in phases if p in TRAINING_PHASES]
    if training_phases and args.processes > 1:
        records += _training_in_workers(args, training_phases)
    elif training_phases:
        training = TrainingPhases(inputs, 1, args.strategy).actions()
        records += [run_phase(p, training[p], 1, log) for p in training_phases]
    log.close()

    (output / "gpu_check.json").write_text(json.dumps(records, indent=1) + "\n")
    header = (f"bench/gpu_check.py --scale {args.scale} --processes {args.processes} --strategy {args.strategy} on "
              f"{_device_name()}: completions capped at {SCALES[args.scale].completion_cap} tokens")
    table = markdown(records, header)
    (output / "gpu_check.md").write_text(table)
    print(table)
    return 0 if all(r["ok"] for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
