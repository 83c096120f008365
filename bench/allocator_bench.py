"""What keeping freed memory in the process (common/allocator.py) saves a training stage, side by side in one run.

Trains the same SFT or GRPO stage (a stage config the demo pipeline wrote; GRPO without its cross-modal
evaluations) for a few steps in a fresh process each time, with glibc's defaults (MET_GRPO_KEEP_FREED_MEMORY=0)
and with freed memory kept, alternating rounds so that machine load drifts hit both alike, and prints the seconds
and minor page faults per step, the peak memory, the ratio of the seconds and the largest weight difference
between the two results (0: only where the memory comes from changes).

    python bench/allocator_bench.py [--stage-config runs/demo_chess_image/stage_configs/sft.yaml
                                     --steps 30 --rounds 2 --num-threads 2]
    python bench/allocator_bench.py --stage-config runs/demo_chess_image/stage_configs/grpo.yaml --steps 6
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from bench.sft_steps import (  # noqa: E402
    alternating, largest_difference, load_stage, run_header, stage_parser, train_once)
from common.allocator import ENV  # noqa: E402

VARIANTS = {"glibc defaults": "0", "freed memory kept": "1"}


def child(stage_config: str, folder: str, steps: int, threads: int) -> None:
    """Runs in the fresh process: trains, then prints one JSON line of what it measured."""
    import resource

    import torch

    from common.allocator import keep_freed_memory

    keep_freed_memory()  # as every entry point does first; a no-op under ENV=0
    torch.set_num_threads(threads)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    per_step, weights = train_once(load_stage(stage_config), folder, steps)
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"per_step": per_step, "faults_per_step": (usage.ru_minflt - before) / steps,
                      "peak_mib": usage.ru_maxrss / 1024, "weights": weights}))


def measure(stage_config: str, folder: str, steps: int, threads: int, setting: str) -> dict:
    command = [sys.executable, os.path.abspath(__file__), "--child", folder, "--stage-config",
               os.path.abspath(stage_config),
               "--steps", str(steps), "--num-threads", str(threads)]
    done = subprocess.run(command, env={**os.environ, ENV: setting}, capture_output=True, text=True, cwd=ROOT)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise SystemExit(f"error: the training in {folder} failed: {tail}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = stage_parser(__doc__.splitlines()[0], steps=30)
    parser.add_argument("--child", metavar="FOLDER", help="(internal) train once in FOLDER and print the record")
    args = parser.parse_args()
    load_stage(args.stage_config)
    if args.child:
        child(args.stage_config, args.child, args.steps, args.num_threads)
        return 0
    runs = {name: [] for name in VARIANTS}
    with tempfile.TemporaryDirectory() as scratch:
        for round_, name in alternating(args.rounds, tuple(VARIANTS)):
            folder = os.path.join(scratch, f"{VARIANTS[name]}r{round_}")
            runs[name].append(measure(args.stage_config, folder, args.steps, args.num_threads, VARIANTS[name]))
        difference = largest_difference(*(runs[name][0]["weights"] for name in VARIANTS))
    print(run_header(args))
    best = {}
    for name, records in runs.items():
        best[name] = min(records, key=lambda record: record["per_step"])
        print(f"{name:17s}: {best[name]['per_step']:.3f} s/step (best round), "
              f"{best[name]['faults_per_step']:,.0f} minor page faults a step, peak {best[name]['peak_mib']:,.0f} MiB")
    default, kept = (best[name]["per_step"] for name in VARIANTS)
    print(f"defaults / kept: {default / kept:.2f}x; largest weight difference after {args.steps} steps: "
          f"{difference:.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
