"""A few steps of a pipeline-written SFT or GRPO stage, for the benches that compare one training setting side by
side."""

from __future__ import annotations

import argparse
import json
import os

import yaml

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

DEFAULT_STAGE = "runs/demo_chess_image/stage_configs/sft.yaml"
DROPPED = ("stop_", "save_")  # no checks, no checkpoints: the training steps alone


def is_grpo(stage: dict) -> bool:
    return "num_generations" in stage


def train_once(stage: dict, folder: str, steps: int, **settings) -> tuple[float, str]:
    """(seconds per step, path of the weights) of `steps` steps of `stage` with `settings` overriding it. A GRPO
    stage trains without its cross-modal evaluations."""
    if is_grpo(stage):
        from grpo.train import main
    else:
        from sft_warmup.train import main

    values = {k: v for k, v in stage.items() if not k.startswith(DROPPED)}
    values.update(output_dir=folder, max_steps=steps, logging_steps=steps, disable_tqdm=True, **settings)
    if is_grpo(stage):
        values.update(cross_modal_eval=False, save_strategy="no")
    path = folder + ".yaml"
    with open(path, "w") as handle:
        yaml.safe_dump(values, handle)
    if main(["--config", path]) != 0:
        raise SystemExit(f"error: the training in {folder} failed")
    state = json.load(open(os.path.join(folder, "trainer_state.json")))
    runtime = next(entry["train_runtime"] for entry in state["log_history"] if "train_runtime" in entry)
    return runtime / steps, os.path.join(folder, "model.safetensors")


def largest_difference(a: str, b: str) -> float:
    from safetensors.torch import load_file

    left, right = load_file(a), load_file(b)
    return max((left[k] - right[k]).abs().max().item() for k in left)


def stage_parser(description: str, steps: int) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--stage-config", default=DEFAULT_STAGE, help="an SFT stage config written by the pipeline")
    parser.add_argument("--steps", type=int, default=steps)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--num-threads", type=int, default=2)
    return parser


def load_stage(path: str) -> dict:
    if not os.path.isfile(path):
        raise SystemExit(f"error: {path} not found: run the recipe's pipeline first "
                         "(python -m pipeline.demo --config configs/demo_chess_image.yaml)")
    return yaml.safe_load(open(path))


def alternating(rounds: int, variants: tuple) -> list[tuple[int, object]]:
    """(round, variant) in the order the benches train them: each round reverses the last one's order, so that
    machine load drifting over the run hits every variant alike."""
    return [(r, v) for r in range(rounds) for v in (variants if r % 2 == 0 else variants[::-1])]


def best_seconds(stage: dict, scratch: str, steps: int, rounds: int, variants: dict[str, dict]) -> dict[str, float]:
    """Each variant's seconds per step, best of `rounds` alternating rounds of `steps` steps of `stage` with the
    variant's settings overriding it (runs in folders under `scratch`)."""
    names = tuple(variants)
    seconds = {name: [] for name in names}
    for round_, name in alternating(rounds, names):
        per_step, _ = train_once(stage, os.path.join(scratch, f"v{names.index(name)}r{round_}"), steps,
                                 **variants[name])
        seconds[name].append(per_step)
    return {name: min(values) for name, values in seconds.items()}


def run_header(args: argparse.Namespace) -> str:
    return f"{args.stage_config}: {args.steps} steps x {args.rounds} rounds, {args.num_threads} threads"
