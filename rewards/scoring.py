"""Per-example MET-Bench scores and their aggregation with 95% intervals.

Chess per example: per-square accuracy over 64 squares, exact FEN (the six fields, whitespace-normalised),
exact board (placement field), changed squares (squares whose contents differ between initial_state and
the target: how many, and how many the prediction gets right) and legal board (python-chess is_valid()
of the prediction). An invalid prediction scores 0 on all of them (its changed squares still count in the
denominator). A target that python-chess does not accept scores 0 too.
Shell per example: accuracy 1/0.
"""

from numbers import Integral

from .confidence import clustered_ratio, wilson_interval
from .fen import fen_squares, is_legal_position, matching_squares
from .parsing import parse_chess_answer, parse_shell_answer

DOMAINS = ("chess", "shell")
SHELL_CHOICES = 3
# A real FEN is under 100 characters; longer targets are not read at all.
_MAX_TARGET_CHARS = 1000


def _check_domain(domain) -> None:
    if domain not in DOMAINS:
        raise ValueError(f"unknown domain {domain!r}: expected one of {', '.join(DOMAINS)}")


def normalise_fen(fen) -> str | None:
    """A FEN's fields joined by single spaces, or None when it is not a bounded string."""
    if not isinstance(fen, str) or len(fen) > _MAX_TARGET_CHARS:
        return None
    return " ".join(fen.split())


def shell_target(target) -> int | None:
    """A shell ground truth (int, or a digit string as in the official data) as an int, else None."""
    if isinstance(target, bool):
        return None
    if isinstance(target, Integral):
        return int(target)
    if isinstance(target, float) and target.is_integer():
        return int(target)
    if isinstance(target, str) and len(target) <= 16:
        stripped = target.strip()
        if stripped.isascii() and stripped.isdigit():
            return int(stripped)
    return None


def score_chess(response, target, initial_state=None) -> dict:
    prediction = parse_chess_answer(response)
    target_fen = normalise_fen(target)
    target_board = fen_squares(target_fen) if target_fen else None
    initial_fen = normalise_fen(initial_state)
    initial_board = fen_squares(initial_fen) if initial_fen else None

    changed = ()
    if target_board is not None and initial_board is not None:
        changed = [i for i, (a, b) in enumerate(zip(initial_board, target_board)) if a != b]
    result = {
        "valid": prediction is not None,
        "accuracy": 0.0,
        "exact_match": 0.0,
        "exact_board_match": 0.0,
        "changed_correct": 0,
        "changed_total": len(changed),
        "legal_board": 0.0,
        "prediction": prediction,
    }
    if prediction is None:
        return result
    predicted_board = fen_squares(prediction)
    result["legal_board"] = float(is_legal_position(prediction))
    if target_board is None or predicted_board is None:
        return result
    result["accuracy"] = matching_squares(predicted_board, target_board) / 64
    result["exact_board_match"] = float(predicted_board == target_board)
    result["exact_match"] = float(prediction == target_fen)
    result["changed_correct"] = sum(predicted_board[i] == target_board[i] for i in changed)
    return result


def score_shell(response, target) -> dict:
    prediction = parse_shell_answer(response, SHELL_CHOICES)
    correct = prediction is not None and prediction == shell_target(target)
    return {"valid": prediction is not None, "accuracy": float(correct), "prediction": prediction}


def score_example(domain: str, response, target, initial_state=None) -> dict:
    """Score one response against its target (see the module docstring for the keys)."""
    _check_domain(domain)
    if domain == "chess":
        return score_chess(response, target, initial_state)
    return score_shell(response, target)


def _rate(per_example: list[dict], key: str) -> tuple[float, float, float]:
    n = len(per_example)
    hits = sum(float(ex.get(key) or 0.0) for ex in per_example)
    lower, upper = wilson_interval(hits, n)
    return (hits / n if n else 0.0), lower, upper


def aggregate(domain: str, per_example: list[dict]) -> dict:
    """Benchmark metrics over score_example results; every value except the counts is a fraction in [0, 1].

    With no examples (or, for changed_square_accuracy, no example with a changed square) the value is 0.0
    and the interval (0, 1).
    """
    _check_domain(domain)
    per_example = list(per_example)
    summary = {"count": len(per_example), "invalid_count": sum(not ex.get("valid") for ex in per_example)}
    if domain == "shell":
        accuracy, lower, upper = _rate(per_example, "accuracy")
    else:
        accuracy, lower, upper = clustered_ratio(
            [float(ex.get("accuracy") or 0.0) for ex in per_example], [1.0] * len(per_example))
    summary.update(accuracy=accuracy, accuracy_ci_lower=lower, accuracy_ci_upper=upper)
    if domain == "chess":
        for name, key in (("exact_match", "exact_match"), ("exact_board_match", "exact_board_match"),
                          ("legal_board_rate", "legal_board")):
            value, lower, upper = _rate(per_example, key)
            summary.update({name: value, f"{name}_ci_lower": lower, f"{name}_ci_upper": upper})
        value, lower, upper = clustered_ratio(
            [float(ex.get("changed_correct") or 0) for ex in per_example],
            [float(ex.get("changed_total") or 0) for ex in per_example])
        summary.update(changed_square_accuracy=value, changed_square_accuracy_ci_lower=lower,
                       changed_square_accuracy_ci_upper=upper)
    return summary
