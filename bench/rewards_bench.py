"""Speed of the chess per-square reward against a straightforward scorer, on one core.

Scores GRPO-like batches of distinct chain-of-thought completions (about 2,000 characters each, 8 per prompt)
with rewards.REWARDS["chess_per_square"] and with an independent straightforward scorer that parses the
evaluator's way: every line from the bottom, the first one holding "final answer" and exactly one six-token
window that chess.Board(...) accepts once `\\boxed` and the protocol's punctuation are spaces, then squares
compared with piece_at. It shares no code with rewards. Both must give identical rewards; the script prints
both times and their ratio.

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

GROUP_SIZE = 8
TARGET_CHARS = 2000
SPACED = "`*[](){}'\",;:."


def _evaluator_board(line: str):
    """The one board of a final-answer line, read the evaluator's way, or None."""
    line = line.replace("\\boxed{", " ").replace("\\boxed", " ")
    for char in SPACED:
        line = line.replace(char, " ")
    tokens = line.split()
    boards = []
    for i in range(len(tokens) - 5):
        try:
            boards.append(chess.Board(" ".join(tokens[i:i + 6])))
        except ValueError:
            pass
    return boards[0] if len(boards) == 1 else None


def naive_chess_reward(completions, final_state, **kwargs) -> list[float]:
    rewards = []
    for completion, target in zip(completions, final_state):
        prediction = None
        for line in reversed(completion.splitlines()):
            if "final answer" in line.lower() and (prediction := _evaluator_board(line)) is not None:
                break
        if prediction is None:
            rewards.append(0.0)
            continue
        truth = chess.Board(target.splitlines()[0].replace("`", "").replace("*", "").strip())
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
    elif kind < 0.65:
        fen = rng.choice(fens)
    elif kind < 0.75:
        fen = fens[-1].replace("/", "", 1)  # two ranks run together: not a FEN
    elif kind < 0.8:
        return "I am not sure about the final position."
    elif kind < 0.85:
        return f"FINAL ANSWER: {fens[-1]}!"  # "!" touches the last field: the evaluator reads no FEN
    elif kind < 0.9:
        return "FINAL ANSWER: " + ",".join(fens[-1].split())  # comma-separated fields parse
    else:
        return f"FINAL ANSWER: {fens[-1]} or maybe {fens[-2]}"
    forms = ["FINAL ANSWER: {}", "**FINAL ANSWER:** `{}`", "FINAL ANSWER: [{}].", "FINAL ANSWER:{}",
             "Final answer: \\boxed{{{}}}"]
    return rng.choice(forms).format(fen)


def build_batch(n: int, seed: int) -> tuple[list[str], list[str]]:
    rng = random.Random(seed)
    completions, targets = [], []
    while len(completions) < n:
        moves, fens = random_game(rng, 10)
        for _ in range(GROUP_SIZE):
            completions.append(reasoning_trace(rng, moves, fens) + "\n" + answer_line(rng, fens))
            targets.append(fens[-1])
    return completions[:n], targets[:n]


def timed(fn, completions, targets, cold: bool) -> tuple[float, list[float]]:
    if cold:
        clear_caches()
    start = time.perf_counter()
    result = fn(completions, final_state=targets)
    return time.perf_counter() - start, result


def best_times(completions, targets, repeats: int) -> dict:
    """Fastest of `repeats` rounds for each scorer; the rounds alternate the scorers, so load from other work
    on the machine falls on all of them alike. Cold runs start with empty caches, warm ones right after one."""
    scorers = {"naive": (naive_chess_reward, False), "cold": (REWARDS["chess_per_square"], True),
               "warm": (REWARDS["chess_per_square"], False)}
    best = {name: (float("inf"), None) for name in scorers}
    for _ in range(repeats):
        for name, (fn, cold) in scorers.items():
            seconds, result = timed(fn, completions, targets, cold)
            best[name] = (min(best[name][0], seconds), result)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--completions", type=int, default=10000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    if args.completions < 1 or args.repeats < 1:
        print("error: --completions and --repeats must be at least 1", file=sys.stderr)
        return 2
    completions, targets = build_batch(args.completions, args.seed)
    assert len(set(completions)) == len(completions), "the completions are meant to be distinct"
    cores = os.sched_getaffinity(0) if hasattr(os, "sched_setaffinity") else None
    try:
        if cores:
            os.sched_setaffinity(0, {min(cores)})  # one core, as the trainer's reward call gets
        best = best_times(completions, targets, args.repeats)
    finally:
        if cores:
            os.sched_setaffinity(0, cores)
    (naive_s, naive), (fast_cold_s, cold), (fast_warm_s, warm) = best["naive"], best["cold"], best["warm"]
    if not cold == warm == naive:
        print("error: the reward disagrees with the straightforward scorer", file=sys.stderr)
        return 1
    mean_chars = sum(map(len, completions)) / len(completions)
    print(f"{len(completions)} completions, {mean_chars:.0f} chars on average, "
          f"mean reward {sum(naive) / len(naive):.3f}, identical rewards: yes")
    print(f"best of {args.repeats} alternating rounds; cold = caches emptied before the run, "
          f"warm = every answer already seen")
    print(f"straightforward scorer : {naive_s:8.3f} s")
    print(f"chess_per_square (cold): {fast_cold_s:8.3f} s   {naive_s / fast_cold_s:6.1f}x faster")
    print(f"chess_per_square (warm): {fast_warm_s:8.3f} s   {naive_s / fast_warm_s:6.1f}x faster")
    return 0


if __name__ == "__main__":
    sys.exit(main())
