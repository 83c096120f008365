"""Actions drawn uniformly, not from games: every chess from/to pair, every shell swap, equally often.

A perception warm-up on the moves of real openings can score well by reading the green square and guessing the
rest from how often each move is played (`d7d6` read as the common `d7d5`); uniform moves leave it nothing to
guess from, so it has to find the red square too.
"""

from __future__ import annotations

import random

import chess

from data_gen.shell import SWAPS


def uniform_actions(domain: str, count: int, seed: int = 0) -> list[str]:
    """`count` actions, seeded: chess `from`+`to` over two distinct squares of the 64 (no promotions: the move
    images of the first moves of a game have none), shell one of the three swaps."""
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    rng = random.Random(f"uniform-actions:{domain}:{seed}")
    if domain == "shell":
        return [rng.choice(SWAPS) for _ in range(count)]
    if domain != "chess":
        raise ValueError(f"domain must be chess or shell, got {domain!r}")
    actions = []
    for _ in range(count):
        start, end = rng.sample(chess.SQUARES, 2)
        actions.append(chess.square_name(start) + chess.square_name(end))
    return actions
