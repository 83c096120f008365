"""What TRL's default gradient checkpointing costs a CPU warm-up, side by side in one run.

Trains the same SFT stage (a stage config the demo pipeline wrote) for a few steps with checkpointing on and off,
alternating rounds so that machine load drifts hit both alike, and prints the seconds per step, their ratio and
the largest weight difference between the two results (0 where checkpointing changes nothing but the time).

    python bench/gradient_checkpointing_bench.py [--stage-config runs/demo_chess_image/stage_configs/sft.yaml
                                                  --steps 12 --rounds 2 --num-threads 2]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import yaml

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

DEFAULT_STAGE = "runs/demo_chess_image/stage_configs/sft.yaml"
DROPPED = ("stop_", "save_", "gradient_checkpointing")  # no checks, no checkpoints: the training steps alone


def train_once(stage: dict, folder: str, checkpointing: bool, steps: int) -> tuple[float, str]:
    from sft_warmup.train import main

    values = {k: v for k, v in stage.items() if not k.startswith(DROPPED)}
    values.update(output_dir=folder, max_steps=steps, gradient_checkpointing=checkpointing, logging_steps=steps,
                  disable_tqdm=True)
    path = folder + ".yaml"
    with open(path, "w") as handle:
        yaml.safe_dump(values, handle)
    if main(["--config", path]) != 0:
        raise SystemExit(f"error: the warm-up in {folder} failed")
    state = json.load(open(os.path.join(folder, "trainer_state.json")))
    runtime = next(entry["train_runtime"] for entry in state["log_history"] if "train_runtime" in entry)
    return runtime / steps, os.path.join(folder, "model.safetensors")


def largest_difference(a: str, b: str) -> float:
    from safetensors.torch import load_file

    left, right = load_file(a), load_file(b)
    return max((left[k] - right[k]).abs().max().item() for k in left)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stage-config", default=DEFAULT_STAGE, help="an SFT stage config written by the pipeline")
    parser.add_argument("--steps", type=int, default=12)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--num-threads", type=int, default=2)
    args = parser.parse_args()
    if not os.path.isfile(args.stage_config):
        raise SystemExit(f"error: {args.stage_config} not found: run the recipe's pipeline first "
                         "(python -m pipeline.demo --config configs/demo_chess_image.yaml)")
    import torch

    torch.set_num_threads(args.num_threads)
    stage = yaml.safe_load(open(args.stage_config))
    seconds = {True: [], False: []}
    with tempfile.TemporaryDirectory() as scratch:
        for round_ in range(args.rounds):
            for checkpointing in (True, False) if round_ % 2 == 0 else (False, True):
                folder = os.path.join(scratch, f"{'on' if checkpointing else 'off'}{round_}")
                per_step, weights = train_once(stage, folder, checkpointing, args.steps)
                seconds[checkpointing].append((per_step, weights))
        difference = largest_difference(seconds[True][0][1], seconds[False][0][1])
    on = min(s for s, _ in seconds[True])
    off = min(s for s, _ in seconds[False])
    print(f"{args.stage_config}: {args.steps} steps x {args.rounds} rounds, {args.num_threads} threads")
    print(f"gradient checkpointing on : {on:.3f} s/step (best round)")
    print(f"gradient checkpointing off: {off:.3f} s/step (best round)")
    print(f"on / off: {on / off:.2f}x; largest weight difference after {args.steps} steps: {difference:.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
