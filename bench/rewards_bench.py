"""Speed of the chess per-square reward against a straightforward scorer, on one core.

Scores GRPO-like batches of chain-of-thought completions (about 2,000 characters each, 8 per prompt)
with rewards.REWARDS["chess_per_square"] and with a scorer that tries chess.Board(...) on every
six-token window of the final-answer line and compares squares with piece_at. Both must give the
same rewards; the script prints both times and their ratio.

    python bench/rewards_bench.py [--completions 10000] [--seed 0]
"""

import argparse
import os
import random
import sys
import time

import chess

from rewards import REWARDS
from rewards.fen import clear_caches
from rewards.parsing import answer_tokens

GROUP_SIZE = 8
TARGET_CHARS = 2000


def naive_chess_reward(completions, final_state, **kwargs) -> list[float]:
    rewards = []
    for completion, target in zip(completions, final_state):
        prediction = None
        for line in reversed(completion.splitlines()):
            if "final answer" not in line.lower():
                continue
            tokens = answer_tokens(line)
            boards = []
            for i in range(len(tokens) - 5):
                try:
                    boards.append(chess.Board(" ".join(tokens[i:i + 6])))
                except ValueError:
                    pass
            if len(boards) == 1:
                prediction = boards[0]
                break
        if prediction is None:
            rewards.append(0.0)
            continue
        truth = chess.Board(target)
        same = sum(prediction.piece_at(sq) == truth.piece_at(sq) for sq in chess.SQUARES)
        rewards.append(same / 64)
    return rewards


def random_game(rng: random.Random, plies: int) -> tuple[list[str], list[str]]:
    board = chess.Board()
    moves, fens = [], [board.fen()]
    for _ in range(plies):
        legal = list(board.legal_moves)
        if not legal:
            break
        move = rng.choice(legal)
        moves.append(move.uci())
        board.push(move)
        fens.append(board.fen())
    return moves, fens


def reasoning_trace(rng: random.Random, moves: list[str], fens: list[str]) -> str:
    lines = ["Let me track the position move by move, starting from the initial FEN."]
    for n, (move, fen) in enumerate(zip(moves, fens[1:]), 1):
        lines.append(f"Move {n}: {move}. The piece on {move[:2]} goes to {move[2:4]}.")
        if rng.random() < 0.5:
            lines.append(f"Board after move {n}: {fen.split()[0]}")
    text = "\n".join(lines)
    while len(text) < TARGET_CHARS - 120:
        text += "\nChecking again: every other square stays as it was before this move."
    return text[-(TARGET_CHARS - 120):]


def answer_line(rng: random.Random, fens: list[str]) -> str:
    kind = rng.random()
    if kind < 0.4:
        fen = fens[-1]
    elif kind < 0.7:
        fen = rng.choice(fens)
    elif kind < 0.8:
        fen = fens[-1].replace("/", "", 1)  # two ranks run together: not a FEN
    elif kind < 0.9:
        return "I am not sure about the final position."
    else:
        return f"FINAL ANSWER: {fens[-1]} or maybe {fens[-2]}"
    return rng.choice(["FINAL ANSWER: {}", "**FINAL ANSWER:** `{}`", "FINAL ANSWER: [{}]."]).format(fen)


def build_batch(n: int, seed: int) -> tuple[list[str], list[str]]:
    rng = random.Random(seed)
    completions, targets = [], []
    while len(completions) < n:
        moves, fens = random_game(rng, 10)
        for _ in range(GROUP_SIZE):
            completions.append(reasoning_trace(rng, moves, fens) + "\n" + answer_line(rng, fens))
            targets.append(fens[-1])
    return completions[:n], targets[:n]


def best_time(fn, completions, targets, repeats: int, cold: bool) -> tuple[float, list[float]]:
    """Fastest of `repeats` runs (the machine may be shared); cold runs start with empty caches."""
    best, result = float("inf"), None
    for _ in range(repeats):
        if cold:
            clear_caches()
        start = time.perf_counter()
        result = fn(completions, final_state=targets)
        best = min(best, time.perf_counter() - start)
    return best, result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--completions", type=int, default=10000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    if args.completions < 1 or args.repeats < 1:
        print("error: --completions and --repeats must be at least 1", file=sys.stderr)
        return 2
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core, as the trainer's reward call gets
    completions, targets = build_batch(args.completions, args.seed)
    fast = REWARDS["chess_per_square"]
    naive_s, naive = best_time(naive_chess_reward, completions, targets, args.repeats, cold=False)
    fast_cold_s, cold = best_time(fast, completions, targets, args.repeats, cold=True)
    fast_warm_s, warm = best_time(fast, completions, targets, args.repeats, cold=False)
    assert cold == naive and warm == naive, "the fast reward disagrees with the straightforward scorer"
    mean_chars = sum(map(len, completions)) / len(completions)
    print(f"{len(completions)} completions, {mean_chars:.0f} chars on average, "
          f"mean reward {sum(naive) / len(naive):.3f}, identical rewards: yes")
    print(f"best of {args.repeats} runs each; cold = caches emptied before the run, "
          f"warm = every FEN already seen")
    print(f"straightforward scorer : {naive_s:8.3f} s")
    print(f"chess_per_square (cold): {fast_cold_s:8.3f} s   {naive_s / fast_cold_s:6.1f}x faster")
    print(f"chess_per_square (warm): {fast_warm_s:8.3f} s   {naive_s / fast_warm_s:6.1f}x faster")
    return 0


if __name__ == "__main__":
    sys.exit(main())
