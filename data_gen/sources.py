"""Trajectory sources: each yields (initial_state, actions, states) in a fixed order, seeded per item."""

from __future__ import annotations

import random
from typing import Iterator

import chess

from data_gen import shell
from data_gen.builtin_games import play_plausible_game
from data_gen.chess_games import trajectory_from_moves
from data_gen.pgn_source import PgnCounts, iter_games
from data_gen.verify import verify_row

MAX_BUILTIN_START_PLY = 40
_BUILTIN_ATTEMPTS = 20


def row_rng(seed: int, domain: str, index: int) -> random.Random:
    # A string seed is hashed with SHA-512 by `random`, so it is the same in every process.
    return random.Random(f"{seed}:{domain}:{index}")


def _builtin_chess(rng: random.Random, num_actions: int, start_ply) -> tuple | None:
    for _ in range(_BUILTIN_ATTEMPTS):
        start = rng.randint(0, MAX_BUILTIN_START_PLY) if start_ply == "random" else start_ply
        moves = play_plausible_game(rng, start + num_actions)
        if moves is None:
            continue
        board = chess.Board()
        for move in moves[:start]:
            board.push(move)
        return trajectory_from_moves(board, moves[start:])
    return None


def make_chunk(task: tuple) -> list[tuple | None]:
    """Trajectories for indices [begin, end) of a random source, each verified (runs in worker processes)."""
    domain, seed, begin, end, num_actions, start_ply = task
    out = []
    for index in range(begin, end):
        rng = row_rng(seed, domain, index)
        if domain == "shell":
            item = shell.random_trajectory(rng, num_actions)
        else:
            item = _builtin_chess(rng, num_actions, start_ply)
        if item is not None:
            verify_row({"example_id": f"candidate-{index}", "initial_state": item[0], "actions": item[1],
                        "states": item[2], "final_state": item[2][-1]}, domain)
        out.append(item)
    return out


def pgn_trajectories(path: str, seed: int, num_actions: int, start_ply, counts: PgnCounts) -> Iterator[tuple]:
    """One trajectory per usable game of the PGN file, in file order."""
    min_plies = num_actions + (0 if start_ply == "random" else start_ply)
    for game_index, (board, moves) in enumerate(iter_games(path, min_plies, counts)):
        if start_ply == "random":
            start = row_rng(seed, "pgn", game_index).randint(0, len(moves) - num_actions)
        else:
            start = start_ply
        for move in moves[:start]:
            board.push(move)
        item = trajectory_from_moves(board, moves[start:start + num_actions])
        verify_row({"example_id": f"game-{counts.read}", "initial_state": item[0], "actions": item[1],
                    "states": item[2], "final_state": item[2][-1]}, "chess")
        yield item
