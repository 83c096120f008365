"""MET-Bench baselines, scored by the same code as the models."""

from .scoring import SHELL_CHOICES, aggregate, score_example, shell_target


def game_start_responses(rows) -> list[str]:
    """The game-start prediction for each chess row: its initial board, written as a final answer."""
    return [f"FINAL ANSWER: {row['initial_state']}" for row in rows]


def game_start_scores(rows) -> list[dict]:
    """Per-example chess scores of predicting the initial board (rows carry initial_state and final_state)."""
    rows = list(rows)
    return [score_example("chess", response, row["final_state"], row["initial_state"])
            for response, row in zip(game_start_responses(rows), rows)]


def game_start_baseline(rows) -> dict:
    """aggregate() of the game-start baseline over chess rows."""
    return aggregate("chess", game_start_scores(rows))


def random_baseline(domain: str = "shell", targets=None, num_choices: int = SHELL_CHOICES) -> float:
    """Expected accuracy of a uniform random choice among num_choices shells.

    Without targets this is 1 / num_choices. With targets it is the mean over them of the chance a
    random guess hits each one (1 / num_choices for a target in range, 0 for one out of range or malformed).
    """
    if domain != "shell":
        raise ValueError(f"the random baseline is defined for the shell domain, not {domain!r}")
    if targets is None:
        return 1.0 / num_choices
    targets = list(targets)
    if not targets:
        return 0.0
    hits = sum(1 for t in targets if (v := shell_target(t)) is not None and 1 <= v <= num_choices)
    return hits / (num_choices * len(targets))
