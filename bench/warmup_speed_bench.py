"""What fewer image tokens and bfloat16 autocast save a warm-up step, side by side in one run.

Trains the SFT stage a pipeline run wrote for a few steps in each variant: the run's tiny model rebuilt at each
image-token count (`--tokens`, same family, size, image size and seed), in float32 or under bfloat16 autocast
(`bf16: true`; the weights and the optimizer stay float32 either way). Rounds alternate so that machine load drifts
hit all alike; prints each variant's seconds per step (best round) and its speed-up over the first variant. The
models are untrained: the step's cost depends on the sequence length and the precision, not on the weights.

    python bench/warmup_speed_bench.py [--stage-config runs/demo_chess_image/stage_configs/sft.yaml
                                        --tokens 64 16 --steps 12 --rounds 2 --num-threads 2]

bfloat16 autocast is fast only on a CPU with bfloat16 instructions (`avx512_bf16` or AMX in /proc/cpuinfo);
elsewhere it is emulated and slower than float32.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bench.sft_steps import best_seconds, load_stage, run_header, stage_parser  # noqa: E402
from common.machine import bf16_instructions  # noqa: E402


def run_model(stage: dict) -> Path:
    """The tiny model folder of the pipeline run that wrote `stage` (the warm-up may start from its perception
    stage, a sibling folder)."""
    return Path(stage["model_name_or_path"]).parent / "model"


def built_as(model_dir: Path) -> tuple[str, str]:
    """(family, size) of the run's tiny model, which the bench rebuilds at each image-token count."""
    from models.tiny import COMPLETE_MARKER, built_as as tiny_built_as

    built = tiny_built_as(model_dir)
    if built is None:
        raise SystemExit(f"error: {model_dir} holds no tiny model (no {COMPLETE_MARKER}): the bench rebuilds the "
                         "run's tiny model at each image-token count, so it needs a run of a tiny recipe")
    return built


def variants(tokens: list[int]) -> dict[str, tuple[int, bool]]:
    return {f"{count} image tokens, {'bfloat16 autocast' if bf16 else 'float32'}": (count, bf16)
            for count in tokens for bf16 in (False, True)}


def main() -> int:
    parser = stage_parser(__doc__.splitlines()[0], steps=12)
    parser.add_argument("--tokens", type=int, nargs="+", default=[64, 16],
                        help="image tokens per image (Gemma 3: a square number dividing the patch grid)")
    args = parser.parse_args()
    stage = load_stage(args.stage_config)
    if stage.get("modality") == "text":
        raise SystemExit(f"error: {args.stage_config} trains on text actions only: image tokens change nothing")
    family, size = built_as(run_model(stage))
    import torch

    from models.tiny import build_tiny_model

    torch.set_num_threads(args.num_threads)
    with tempfile.TemporaryDirectory() as scratch:
        models = {}
        for count in args.tokens:
            try:
                models[count] = str(build_tiny_model(os.path.join(scratch, f"model{count}"), family=family, size=size,
                                                     seed=stage.get("seed", 0), image_size=stage["image_size"],
                                                     image_tokens=count))
            except ValueError as error:
                raise SystemExit(f"error: {count} image tokens: {error}") from None
        settings = {name: {"model_name_or_path": models[count], "bf16": bf16}
                    for name, (count, bf16) in variants(args.tokens).items()}
        best = best_seconds(stage, scratch, args.steps, args.rounds, settings)
    first = next(iter(best.values()))
    print(f"{run_header(args)}; CPU bfloat16 instructions: {bf16_instructions()}")
    for name, per_step in best.items():
        print(f"{name:38}: {per_step:.3f} s/step (best round), speed-up over the first: {first / per_step:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
