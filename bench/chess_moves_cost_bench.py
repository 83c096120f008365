"""What the chess recipe costs at more moves than 3: warm-up steps and decoding measured side by side in one run.

The table's chess recipes run at 3 moves, not the paper's 10. This measures, on a finished chess run's own stage
config and model, the seconds of a warm-up step on `update` demonstrations of 3, 5 and 10 moves and the seconds to
decode test prompts of that length to its answer budget (greedy, the budget held to, as an untrained model does),
and scales the run's measured stage seconds by those ratios. The result is a floor on each length's time: it
assumes as many warm-up and GRPO steps as 3 moves took, where longer games need more.

    python bench/chess_moves_cost_bench.py [--run runs/table/chess-text --moves 3 5 10 --steps 8 --prompts 100]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time

import yaml

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

LIMIT_S = 900  # a table setting's limit (issue: each setting <= 15 minutes)
DECODE_STAGES = ("eval_base", "eval_sft", "eval_grpo", "grpo")  # generation-bound: scale with the answer budget
STEP_STAGES = ("perception", "sft")                              # scale with a warm-up step


def answer_budget(rows: list[dict], moves: int, tokenizer, recipe_budget: int, recipe_moves: int) -> int:
    """The longest `update` answer at `moves` moves, with the recipe's own margin over its longest answer."""
    from data_gen.schema import truncate_row
    from sft_warmup.demonstrations import make_demonstration

    def longest(count: int) -> int:
        return max(len(tokenizer(make_demonstration(truncate_row(row, count), "chess", "update"))["input_ids"])
                   for row in rows)

    return math.ceil(longest(moves) * recipe_budget / longest(recipe_moves))


def decode_seconds(model, processor, rows: list[dict], moves: int, budget: int, batch_size: int) -> float:
    from data_gen.prompts import build_prompt
    from data_gen.schema import truncate_row
    from inference.generate import generate_responses

    prompts = [build_prompt(truncate_row(row, moves), "chess", "chain-of-thought", "text") for row in rows]
    start = time.perf_counter()
    generate_responses(model, processor, prompts, max_new_tokens=budget, batch_size=batch_size, progress=False)
    return time.perf_counter() - start


def step_seconds(stage: dict, folder: str, moves: int, steps: int) -> float:
    from bench.sft_steps import train_once

    # room for the longer prompt and answer (a text move and its `update` step take well under 96 tokens)
    longer = {**stage, "num_actions": moves, "max_length": max(stage.get("max_length", 512), 96 * moves + 256)}
    per_step, _ = train_once(longer, folder, steps, gradient_checkpointing=False)
    return per_step


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", default="runs/table/chess-text", help="a finished chess run of pipeline.demo")
    parser.add_argument("--moves", type=int, nargs="+", default=[3, 5, 10])
    parser.add_argument("--steps", type=int, default=8, help="warm-up steps timed per length")
    parser.add_argument("--prompts", type=int, default=100, help="test prompts decoded per length")
    parser.add_argument("--num-threads", type=int, default=2)
    args = parser.parse_args()
    stage_path = os.path.join(args.run, "stage_configs", "sft.yaml")
    if not os.path.isfile(stage_path) or not os.path.isdir(os.path.join(args.run, "stages")):
        raise SystemExit(f"error: {args.run} is not a finished chess run: run "
                         "python -m pipeline.demo --config configs/demo_chess_text.yaml first")
    stage = yaml.safe_load(open(stage_path))
    if stage.get("domain") != "chess":
        raise SystemExit(f"error: {args.run} is a {stage.get('domain')} run, not chess")
    recipe_moves = stage["num_actions"]
    if recipe_moves not in args.moves:
        raise SystemExit(f"error: --moves must include the run's own {recipe_moves} moves (the ratios' base)")
    import torch

    from data_gen.loader import load_split
    from models.loading import load_model_and_processor

    torch.set_num_threads(args.num_threads)
    grpo_stage = yaml.safe_load(open(os.path.join(args.run, "stage_configs", "grpo.yaml")))
    recipe_budget = grpo_stage["max_completion_length"]
    rows = list(load_split("chess", path=stage["dataset_path"], split="test", images=False))[:args.prompts]
    if min(len(row["actions"]) for row in rows) < max(args.moves):
        raise SystemExit(f"error: the run's games are shorter than {max(args.moves)} moves (data.trajectory_actions)")
    model, processor = load_model_and_processor(os.path.join(args.run, "model"), dtype=torch.float32)
    tokenizer = processor.tokenizer
    measured = {}
    with tempfile.TemporaryDirectory() as scratch:
        for moves in args.moves:
            budget = answer_budget(rows, moves, tokenizer, recipe_budget, recipe_moves)
            step = step_seconds(stage, os.path.join(scratch, f"moves{moves}"), moves, args.steps)
            decode = decode_seconds(model, processor, rows, moves, budget, batch_size=len(rows))
            measured[moves] = {"budget": budget, "step": step, "decode": decode}
    seconds = {}
    for name in os.listdir(os.path.join(args.run, "stages")):
        seconds[name.removesuffix(".json")] = json.load(open(os.path.join(args.run, "stages", name)))["seconds"]
    base = measured[recipe_moves]
    print(f"{args.run}: {args.steps} warm-up steps and {len(rows)} test prompts per length, {args.num_threads} threads")
    print("| moves | answer budget | s / warm-up step | decode s | step ratio | decode ratio | floor on the run | "
          f"of the {LIMIT_S} s limit |")
    print("|---|---|---|---|---|---|---|---|")
    for moves, m in measured.items():
        step_ratio, decode_ratio = m["step"] / base["step"], m["decode"] / base["decode"]
        total = sum(value * (step_ratio if stage_name in STEP_STAGES else
                             decode_ratio if stage_name in DECODE_STAGES else 1.0)
                    for stage_name, value in seconds.items())
        print(f"| {moves} | {m['budget']} | {m['step']:.2f} | {m['decode']:.1f} | {step_ratio:.2f}x | "
              f"{decode_ratio:.2f}x | {total:,.0f} s | {total / LIMIT_S:.0%} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
