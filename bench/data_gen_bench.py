"""Data generation speed: rows/s per domain (lazy images), images/s, and our renderer against chess.svg + cairosvg.

Prints both rendering paths measured side by side in one run, on the same moves, with their ratio.
Usage: python bench/data_gen_bench.py [--rows N] [--images N] [--full]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import chess
import chess.svg

from data_gen.generate import PUBLISHED_SIZES, generate_dataset
from data_gen.render import encode_png, render_chess_move, render_shell_swap


def _moves(n: int) -> list[str]:
    import random

    from data_gen.builtin_games import play_plausible_game

    rng, moves = random.Random(0), []
    while len(moves) < n:
        game = play_plausible_game(rng, 10) or []
        moves += [m.uci() for m in game]
    return moves[:n]


def _svg_png(uci: str, size: int) -> bytes:
    import cairosvg

    move = chess.Move.from_uci(uci)
    svg = chess.svg.board(None, fill={move.from_square: "#28c83c", move.to_square: "#e12d2d"},
                          arrows=[chess.svg.Arrow(move.from_square, move.to_square)], size=size)
    return cairosvg.svg2png(bytestring=svg.encode())


def _rate(fn, items) -> float:
    start = time.perf_counter()
    for item in items:
        fn(item)
    return len(items) / (time.perf_counter() - start)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=5_000, help="rows per domain for the generation rate")
    parser.add_argument("--images", type=int, default=300, help="move images per rendering path")
    parser.add_argument("--size", type=int, default=448)
    parser.add_argument("--full", action="store_true", help="generate the full published sizes of both domains")
    args = parser.parse_args()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")

    moves = _moves(args.images)
    ours = _rate(lambda u: encode_png(render_chess_move(u, args.size)), moves)
    ours_raw = _rate(lambda u: render_chess_move(u, args.size), moves)
    svg = _rate(lambda u: _svg_png(u, args.size), moves)
    shell = _rate(lambda a: encode_png(render_shell_swap(a, args.size)), ["1 swap 2", "1 swap 3", "2 swap 3"] * 100)
    print(f"chess images/s, PNG bytes ({args.size} px): pillow {ours:.0f}  chess.svg+cairosvg {svg:.1f}  "
          f"ratio {ours / svg:.1f}x")
    print(f"chess images/s, PIL image only (lazy access): pillow {ours_raw:.0f}")
    print(f"shell images/s, PNG bytes: pillow {shell:.0f}")

    total_seconds, cpu_start = 0.0, os.times()
    with tempfile.TemporaryDirectory() as tmp:
        for domain in ("chess", "shell"):
            sizes = PUBLISHED_SIZES[domain] if args.full else {"train": args.rows, "validation": 0, "test": 0}
            start = time.perf_counter()
            summary = generate_dataset(domain, os.path.join(tmp, domain), num_actions=10, images="lazy", **sizes)
            seconds = time.perf_counter() - start
            total_seconds += seconds
            rows = sum(summary["rows"].values())
            extra = "".join(f", test {k} {100 * v:.1f}%" for k, v in summary["baseline_test"].items())
            print(f"{domain}: {rows} rows (10 actions, lazy) in {seconds:.1f} s = {rows / seconds:.0f} rows/s{extra}")
    cpu = os.times()
    used = (cpu.user - cpu_start.user) + (cpu.children_user - cpu_start.children_user)
    print(f"both domains: {total_seconds:.1f} s wall, {used:.1f} s CPU (load average now {os.getloadavg()[0]:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
