"""Shell Game rules: the ball sits under shell 1, 2 or 3; `x swap y` (x < y) exchanges two shells."""

from __future__ import annotations

import random
import re

SHELLS = (1, 2, 3)
SWAPS = ("1 swap 2", "1 swap 3", "2 swap 3")
_SWAP_RE = re.compile(r"^([123]) swap ([123])$")


def parse_swap(action: str) -> tuple[int, int]:
    match = _SWAP_RE.match(action)
    if not match or not int(match.group(1)) < int(match.group(2)):
        raise ValueError(f"not a shell swap 'x swap y' with x < y: {action!r}")
    return int(match.group(1)), int(match.group(2))


def apply_swap(ball: int, action: str) -> int:
    x, y = parse_swap(action)
    return y if ball == x else x if ball == y else ball


def count_trajectories(num_actions: int) -> int:
    """How many distinct (initial state, swap sequence) pairs exist."""
    return len(SHELLS) * len(SWAPS) ** num_actions


def random_trajectory(rng: random.Random, num_actions: int) -> tuple[int, list[str], list[int]]:
    ball = rng.choice(SHELLS)
    actions = [rng.choice(SWAPS) for _ in range(num_actions)]
    states = [ball]
    for action in actions:
        states.append(apply_swap(states[-1], action))
    return ball, actions, states
