"""Answer parsing, MET-Bench scoring and GRPO rewards (pure Python: python-chess, no torch)."""

from .registry import REWARDS, get_reward

__all__ = ["REWARDS", "get_reward"]
