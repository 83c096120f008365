"""Batched greedy generation against one-example-at-a-time on the tiny Gemma 3: same prompts, side by side.

Usage: python bench/generation_bench.py [--examples 64] [--batch-size 16 32 64] [--max-new-tokens 32] [--size test]
"""

from __future__ import annotations

import argparse
import random
import tempfile
import time

import torch


def shell_prompts(count: int, num_actions: int, seed: int = 0) -> list[dict]:
    from data_gen.prompts import build_prompt

    rng = random.Random(seed)
    prompts = []
    for i in range(count):
        actions = [" swap ".join(map(str, sorted(rng.sample([1, 2, 3], 2)))) for _ in range(num_actions)]
        row = {"example_id": f"bench-{i}", "initial_state": rng.randint(1, 3), "actions": actions,
               "states": [1] * (num_actions + 1), "final_state": 1}
        prompts.append(build_prompt(row, "shell", "chain-of-thought", "text"))
    return prompts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=64)
    parser.add_argument("--batch-size", type=int, nargs="+", default=[16, 32, 64])
    parser.add_argument("--max-new-tokens", type=int, default=32)
    parser.add_argument("--num-actions", type=int, default=10)
    parser.add_argument("--size", default="test", choices=("test", "demo"))
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    from transformers import AutoModelForImageTextToText, AutoProcessor

    from inference.generate import generate_responses
    from models.tiny import build_tiny_model

    with tempfile.TemporaryDirectory() as folder:
        path = build_tiny_model(f"{folder}/gemma3", family="gemma3", size=args.size)
        model = AutoModelForImageTextToText.from_pretrained(path)
        processor = AutoProcessor.from_pretrained(path)
    prompts = shell_prompts(args.examples, args.num_actions)
    generate_responses(model, processor, prompts[:2], max_new_tokens=4, progress=False)  # warm-up

    start = time.perf_counter()
    single = [generate_responses(model, processor, [p], max_new_tokens=args.max_new_tokens, progress=False)[0]
              for p in prompts]
    single_s = time.perf_counter() - start
    print(f"tiny gemma3 ({args.size}), {args.examples} shell CoT prompts, {args.max_new_tokens} new tokens, "
          f"{args.threads} thread(s)")
    print(f"one at a time     : {single_s:7.2f} s  ({args.examples / single_s:6.1f} ex/s)")
    for batch_size in args.batch_size:
        start = time.perf_counter()
        batched = generate_responses(model, processor, prompts, max_new_tokens=args.max_new_tokens,
                                     batch_size=batch_size, progress=False)
        batched_s = time.perf_counter() - start
        same = sum(a == b for a, b in zip(batched, single))
        print(f"batched (bs={batch_size:<3}) : {batched_s:7.2f} s  ({args.examples / batched_s:6.1f} ex/s)  "
              f"speed-up {single_s / batched_s:5.1f}x  identical outputs {same}/{args.examples}")

if __name__ == "__main__":
    main()
