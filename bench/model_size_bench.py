"""What a smaller tiny model saves a warm-up step, side by side in one run.

Trains the SFT stage a pipeline run wrote for a few steps on the run's tiny model rebuilt at each size (`--sizes`,
same family, image geometry and seed). Rounds alternate so that machine load drifts hit all alike; prints each
size's seconds per step (best round) and its speed-up over the first. The models are untrained: a step's cost
depends on the model's shape and the sequence lengths, not on the weights. Whether a size still learns is the
pipeline's to show, not this bench's.

    python bench/model_size_bench.py [--stage-config runs/demo_chess_text/stage_configs/sft.yaml
                                      --sizes demo demo-narrow --steps 10 --rounds 2 --num-threads 2]
"""

from __future__ import annotations

import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bench.sft_steps import best_seconds, load_stage, run_header, stage_parser  # noqa: E402
from bench.warmup_speed_bench import built_as, run_model  # noqa: E402
from common.constants import TINY_SIZES  # noqa: E402

DEFAULT_STAGE = "runs/demo_chess_text/stage_configs/sft.yaml"


def main() -> int:
    parser = stage_parser(__doc__.splitlines()[0], steps=10)
    parser.set_defaults(stage_config=DEFAULT_STAGE)
    parser.add_argument("--sizes", nargs="+", default=["demo", "demo-narrow"], choices=TINY_SIZES,
                        help="tiny model sizes, the first the one the others are compared with")
    args = parser.parse_args()
    stage = load_stage(args.stage_config)
    model_dir = run_model(stage)
    family, _ = built_as(model_dir)
    import torch

    from models.tiny import build_tiny_model, built_geometry

    image = built_geometry(model_dir)
    torch.set_num_threads(args.num_threads)
    with tempfile.TemporaryDirectory() as scratch:
        settings = {size: {"model_name_or_path": str(build_tiny_model(
            os.path.join(scratch, f"model-{size}"), family=family, size=size, seed=stage.get("seed", 0),
            image_size=image.size, image_tokens=image.tokens))} for size in dict.fromkeys(args.sizes)}
        best = best_seconds(stage, scratch, args.steps, args.rounds, settings)
    first = next(iter(best.values()))
    print(run_header(args))
    for size, per_step in best.items():
        print(f"{size:14}: {per_step:.3f} s/step (best round), speed-up over the first: {first / per_step:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
