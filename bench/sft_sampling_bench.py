"""What batches of one modality save a mixed text-and-image warm-up, side by side in one run.

Trains the same SFT stage (a stage config the demo pipeline wrote) for a few steps three ways: shuffled mixed
batches, batches grouped by length (`train_sampling_strategy: group_by_length`) and batches of one modality taking
turns (`modality_batches: true`), alternating rounds so that machine load drifts hit all alike, and prints the
seconds per step and the ratios to shuffled. In a mixed batch every text trajectory is padded to the length of the
image ones. Grouped, about ten batches of one modality come in a row, which changes what the warm-up learns
(docs/four_settings.md), not only its speed; modality batches take turns step by step.

    python bench/sft_sampling_bench.py [--stage-config runs/demo_chess_image/stage_configs/sft.yaml
                                        --steps S --rounds 2 --num-threads 2]
(steps: two of the length-grouped sampler's mega-batches unless given)
"""

from __future__ import annotations

import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bench.sft_steps import best_seconds, load_stage, run_header, stage_parser  # noqa: E402

VARIANTS = {
    "shuffled batches (mixed)": {"modality_batches": False},
    "grouped by length (runs of one modality)": {"train_sampling_strategy": "group_by_length",
                                                 "remove_unused_columns": False, "modality_batches": False},
    "modality batches (taking turns)": {"modality_batches": True},
}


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
    if stage.get("mix_per") != "trajectory":
        raise SystemExit(f"error: {args.stage_config} mixes per action ({stage.get('mix_per', 'action')}): "
                         "no example is of one modality")
    args.steps = args.steps or 2 * mega_batch(stage["num_demonstrations"], stage["per_device_train_batch_size"])
    import torch

    torch.set_num_threads(args.num_threads)
    with tempfile.TemporaryDirectory() as scratch:
        best = best_seconds(stage, scratch, args.steps, args.rounds, VARIANTS)
    shuffled = best["shuffled batches (mixed)"]
    print(run_header(args))
    for name, per_step in best.items():
        print(f"{name:42}: {per_step:.3f} s/step (best round), shuffled / this: {shuffled / per_step:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
