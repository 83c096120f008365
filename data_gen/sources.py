"""Trajectory sources: each yields (initial_state, actions, states) in a fixed order, seeded per item."""

from __future__ import annotations

import contextlib
import gc
import random
from typing import Callable, Iterator

from data_gen import shell
from data_gen.builtin_games import play_plausible_trajectory
from data_gen.chess_games import trajectory_from_moves
from data_gen.pgn_source import PgnCounts, iter_games
from data_gen.verify import check_generated

MAX_BUILTIN_START_PLY = 40
_BUILTIN_ATTEMPTS = 20


def row_rng(seed: int, domain: str, index: int) -> random.Random:
    # A string seed is hashed with SHA-512 by `random`, so it is the same in every process.
    return random.Random(f"{seed}:{domain}:{index}")


def _builtin_chess(rng: random.Random, num_actions: int, start_ply) -> tuple | None:
    for _ in range(_BUILTIN_ATTEMPTS):
        start = rng.randint(0, MAX_BUILTIN_START_PLY) if start_ply == "random" else start_ply
        item = play_plausible_trajectory(rng, start, num_actions)
        if item is not None:
            return item
    return None


def iter_candidates(domain: str, seed: int, begin: int, end: int, num_actions: int, start_ply) -> Iterator[tuple | None]:
    """Trajectories for indices [begin, end) of a random source, each checked; None where a game ended too soon."""
    for index in range(begin, end):
        rng = row_rng(seed, domain, index)
        if domain == "shell":
            item = shell.random_trajectory(rng, num_actions)
        else:
            item = _builtin_chess(rng, num_actions, start_ply)
        if item is not None:
            check_generated(item, domain, f"candidate-{index}")
        yield item


@contextlib.contextmanager
def gc_paused():
    """Pause the cyclic garbage collector: generation makes millions of short-lived objects and no
    cycles, and the collector's passes over the growing list of rows would cost more than the work."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def make_chunk(task: tuple, stopped: Callable[[], bool] = lambda: False) -> list[tuple | None]:
    """`iter_candidates(*task)` as a list (runs in worker processes); cut short once `stopped()`, whose caller
    no longer wants the result."""
    with gc_paused():
        chunk = []
        for item in iter_candidates(*task):
            if stopped():
                break
            chunk.append(item)
        return chunk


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
        check_generated(item, "chess", f"game-{counts.read}")
        yield item
