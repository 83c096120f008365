"""What TRL's default gradient checkpointing costs a CPU training stage, side by side in one run.

Trains the same SFT or GRPO stage (a stage config the demo pipeline wrote; GRPO without its cross-modal
evaluations) for a few steps with checkpointing on and off,
alternating rounds so that machine load drifts hit both alike, and prints the seconds per step, their ratio and
the largest weight difference between the two results (0 where checkpointing changes nothing but the time).

    python bench/gradient_checkpointing_bench.py [--stage-config runs/demo_chess_image/stage_configs/sft.yaml
                                                  --steps 12 --rounds 2 --num-threads 2]
    python bench/gradient_checkpointing_bench.py --stage-config runs/demo_chess_image/stage_configs/grpo.yaml --steps 6
"""

from __future__ import annotations

import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bench.sft_steps import (  # noqa: E402
    alternating, largest_difference, load_stage, run_header, stage_parser, train_once)


def main() -> int:
    args = stage_parser(__doc__.splitlines()[0], steps=12).parse_args()
    stage = load_stage(args.stage_config)
    import torch

    torch.set_num_threads(args.num_threads)
    seconds = {True: [], False: []}
    with tempfile.TemporaryDirectory() as scratch:
        for round_, checkpointing in alternating(args.rounds, (True, False)):
            folder = os.path.join(scratch, f"{'on' if checkpointing else 'off'}{round_}")
            per_step, weights = train_once(stage, folder, args.steps, gradient_checkpointing=checkpointing)
            seconds[checkpointing].append((per_step, weights))
        difference = largest_difference(seconds[True][0][1], seconds[False][0][1])
    on = min(s for s, _ in seconds[True])
    off = min(s for s, _ in seconds[False])
    print(run_header(args))
    print(f"gradient checkpointing on : {on:.3f} s/step (best round)")
    print(f"gradient checkpointing off: {off:.3f} s/step (best round)")
    print(f"on / off: {on / off:.2f}x; largest weight difference after {args.steps} steps: {difference:.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
