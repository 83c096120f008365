"""Reward functions by the names the training configs use."""

from .functions import chess_per_square, format_reward, shell_binary

REWARDS = {
    "chess_per_square": chess_per_square,
    "shell_binary": shell_binary,
    "format": format_reward,
}


def get_reward(name: str):
    """The reward function registered as `name`; ValueError naming the known ones otherwise."""
    try:
        return REWARDS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown reward {name!r}: expected one of {', '.join(REWARDS)}") from None
