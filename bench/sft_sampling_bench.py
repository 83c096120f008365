"""What length-grouped batches save a mixed text-and-image warm-up, side by side in one run.

Trains the same SFT stage (a stage config the demo pipeline wrote) for a few steps with shuffled batches and with
`train_sampling_strategy: group_by_length`, alternating rounds so that machine load drifts hit both alike, and
prints the seconds per step and their ratio. In a mixed batch every text trajectory is padded to the length of the
image ones; grouped, the batches are of one modality, which changes what the warm-up learns (README), not only
its speed.

    python bench/sft_sampling_bench.py [--stage-config runs/demo_chess_image/stage_configs/sft.yaml
                                        --steps S --rounds 2 --num-threads 2]
(steps: two of the length-grouped sampler's mega-batches unless given)
"""

from __future__ import annotations

import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bench.sft_steps import alternating, load_stage, stage_parser, train_once  # noqa: E402

STRATEGIES = ("random", "group_by_length")


def mega_batch(examples: int, batch_size: int) -> int:
    """Batches in one of transformers' length-sorted mega-batches (`get_length_grouped_indices`): the long
    batches of each come first, so only whole mega-batches time both modalities in their proportions."""
    return max(1, min(examples // (batch_size * 4), 50))


def main() -> int:
    args = stage_parser(__doc__.splitlines()[0], steps=None).parse_args()
    stage = load_stage(args.stage_config)
    if stage.get("modality") != "mixed":
        raise SystemExit(f"error: {args.stage_config} trains on one modality ({stage.get('modality')}): "
                         "its batches pad little either way")
    args.steps = args.steps or 2 * mega_batch(stage["num_demonstrations"], stage["per_device_train_batch_size"])
    import torch

    torch.set_num_threads(args.num_threads)
    seconds = {strategy: [] for strategy in STRATEGIES}
    with tempfile.TemporaryDirectory() as scratch:
        for round_, strategy in alternating(args.rounds, STRATEGIES):
            per_step, _ = train_once(stage, os.path.join(scratch, f"{strategy}{round_}"), args.steps,
                                     train_sampling_strategy=strategy, remove_unused_columns=False)
            seconds[strategy].append(per_step)
    shuffled, grouped = min(seconds["random"]), min(seconds["group_by_length"])
    print(f"{args.stage_config}: {args.steps} steps x {args.rounds} rounds, {args.num_threads} threads")
    for label, per_step in (("shuffled batches (mixed)", shuffled), ("grouped by length (one modality)", grouped)):
        print(f"{label:32}: {per_step:.3f} s/step (best round)")
    print(f"shuffled / grouped: {shuffled / grouped:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
