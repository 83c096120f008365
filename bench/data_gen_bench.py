"""Data generation speed: rows/s and images/s per domain, and our chess renderer against chess.svg + cairosvg.

Everything is measured side by side in one run, on the same moves. CPU seconds include the worker processes.
Usage: python bench/data_gen_bench.py [--rows N] [--images N] [--size PX] [--rounds N] [--full]
  --full also generates the full published split sizes of both domains (10 actions, lazy images) and
  prints their wall and CPU seconds (the goal: both together in under 2 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import os
import random
import resource
import sys
import tempfile
import time

import chess
import chess.svg

from data_gen.builtin_games import play_plausible_game
from data_gen.generate import PUBLISHED_SIZES, generate_dataset
from data_gen.render import encode_png, encoded_action, render_chess_move, render_shell_swap
from data_gen.shell import SWAPS


def _moves(n: int) -> list[str]:
    rng, moves = random.Random(0), []
    while len(moves) < n:
        moves += [m.uci() for m in play_plausible_game(rng, 10) or []]
    return moves[:n]


def _svg_png(uci: str, size: int) -> bytes:
    import cairosvg

    move = chess.Move.from_uci(uci)
    svg = chess.svg.board(None, fill={move.from_square: "#28c83c", move.to_square: "#e12d2d"},
                          arrows=[(move.from_square, move.to_square)], size=size)
    return cairosvg.svg2png(bytestring=svg.encode())


def _cpu() -> float:
    """CPU seconds (user + system) of this process and its finished children."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _rate(fn, items) -> float:
    """Items per CPU second (the machine is shared: wall time would measure the other users)."""
    start = _cpu()
    for item in items:
        fn(item)
    return len(items) / max(_cpu() - start, 1e-9)


def _generate(tmp: str, domain: str, sizes: dict, images: str, size: int) -> tuple[int, float, float]:
    wall, cpu = time.perf_counter(), _cpu()
    summary = generate_dataset(domain, os.path.join(tmp, f"{domain}-{images}-{sum(sizes.values())}"),
                               num_actions=10, images=images, image_size=size, **sizes)
    return sum(summary["rows"].values()), time.perf_counter() - wall, _cpu() - cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=5_000, help="rows per domain for the generation rate")
    parser.add_argument("--images", type=int, default=300, help="move images per rendering path")
    parser.add_argument("--size", type=int, default=448)
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds of the two rendering paths")
    parser.add_argument("--full", action="store_true", help="also generate the full published sizes of both domains")
    args = parser.parse_args()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")

    moves = _moves(args.images)
    swaps = [SWAPS[i % 3] for i in range(args.images)]
    # The two paths alternate over several rounds, so a slow spell of the machine hits both alike.
    rounds = []
    for _ in range(args.rounds):
        ours = _rate(lambda u: encode_png(render_chess_move(u, args.size)), moves)
        svg = _rate(lambda u: _svg_png(u, args.size), moves)
        rounds.append((ours / svg, ours, svg))
    rounds.sort()
    ratio, ours_png, svg_png = rounds[len(rounds) // 2]
    print(f"rendering, images per CPU second ({args.size} px, {args.images} images each, median of {args.rounds} "
          "alternating rounds):")
    print(f"  chess PNG   pillow {ours_png:8.0f}   chess.svg+cairosvg {svg_png:6.1f}   ratio {ratio:5.1f}x"
          f"  (each image drawn and encoded; rounds {rounds[0][0]:.1f}x-{rounds[-1][0]:.1f}x)")
    print(f"  chess lazy  {_rate(lambda u: render_chess_move(u, args.size), moves):8.0f}   "
          f"embed (cached PNG) {_rate(lambda u: encoded_action('chess', u, args.size), moves):8.0f}")
    print(f"  shell lazy  {_rate(lambda a: render_shell_swap(a, args.size), swaps):8.0f}   "
          f"embed (cached PNG) {_rate(lambda a: encoded_action('shell', a, args.size), swaps):8.0f}")

    with tempfile.TemporaryDirectory() as tmp:
        print(f"generation, {args.rows} train rows per domain, 10 actions (rows and images per CPU second):")
        for domain in ("chess", "shell"):
            sizes = {"train": args.rows, "validation": 0, "test": 0}
            line = [f"  {domain}:"]
            for images in ("lazy", "embed"):
                rows, wall, cpu = _generate(tmp, domain, sizes, images, args.size)
                rate = f"{rows / cpu:.0f} rows/s"
                if images == "embed":
                    rate += f" = {10 * rows / cpu:.0f} images/s"
                    rate += f", {10 * rows / cpu / svg_png:.0f}x chess.svg+cairosvg" if domain == "chess" else ""
                line.append(f"{images} {rate} ({cpu:.1f} s CPU, {wall:.1f} s wall)")
            print("   ".join(line))
        if args.full:
            print("full published sizes, 10 actions, lazy images:")
            total_wall = total_cpu = 0.0
            for domain in ("chess", "shell"):
                rows, wall, cpu = _generate(tmp, domain, PUBLISHED_SIZES[domain], "lazy", args.size)
                total_wall, total_cpu = total_wall + wall, total_cpu + cpu
                print(f"  {domain}: {rows} rows in {wall:.1f} s wall, {cpu:.1f} s CPU")
            print(f"  both: {total_wall:.1f} s wall, {total_cpu:.1f} s CPU on {os.cpu_count()} cores "
                  f"(load average now {os.getloadavg()[0]:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
