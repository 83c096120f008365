"""Per-example MET-Bench scores and their aggregation with 95% intervals, as the authors' evaluator scores.

Ground truths and initial states are read as the evaluator reads them (read_state): the first line, backticks
and `*` removed, stripped.
Chess per example: per-square accuracy over 64 squares (same piece or both empty), exact FEN (python-chess's
own FEN of prediction and target equal: `chess.Board(fen).fen()`), exact board (piece placement), changed
squares (squares whose contents differ between initial_state and the target: how many, and how many the
prediction gets right) and legal board (python-chess is_valid() of the prediction). An invalid prediction
scores 0 on all of them (its changed squares still count in the denominator). A target that python-chess does
not accept scores 0 too.
Shell per example: accuracy 1/0.
"""

from numbers import Integral

from .confidence import clustered_metric, rate_metric
from .fen import canonical_fen, fen_squares, is_legal_position, matching_squares
from .parsing import parse_chess_answer, parse_shell_answer

DOMAINS = ("chess", "shell")
SHELL_CHOICES = 3


def _check_domain(domain) -> None:
    if domain not in DOMAINS:
        raise ValueError(f"unknown domain {domain!r}: expected one of {', '.join(DOMAINS)}")


def read_state(value) -> str | None:
    """A ground truth or initial state as the evaluator reads it: its first line (str.splitlines()), backticks
    and `*` removed, stripped; an int is read as its decimal digits. Other types give None.

    The protocol does not say whether the value is stripped before its first line is taken; the first line of
    the value as given is the stricter reading (a value starting with a line break reads as empty).
    """
    if isinstance(value, bool):
        return None
    if isinstance(value, Integral):
        value = str(int(value))
    if not isinstance(value, str):
        return None
    lines = value.splitlines()
    return (lines[0] if lines else "").replace("`", "").replace("*", "").strip()


def shell_target(target) -> int | None:
    """A shell ground truth (an int, or a digit string as in the official data) as an int, else None.

    The prediction is a single digit, so a target counts only when read_state gives its plain decimal
    digits: "02", "+2" and "2.0" match no prediction (the stricter reading of comparing the two).
    """
    text = read_state(target)
    if not text or not text.isascii() or not text.isdigit() or str(int(text)) != text:
        return None
    return int(text)


def score_chess(response, target, initial_state=None) -> dict:
    prediction = parse_chess_answer(response)
    target_fen = read_state(target)
    target_board = fen_squares(target_fen)
    initial_board = fen_squares(read_state(initial_state))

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
    result["exact_match"] = float(canonical_fen(prediction) == canonical_fen(target_fen))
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


def _hits(per_example: list[dict], key: str) -> int:
    return sum(float(ex.get(key) or 0.0) >= 1.0 for ex in per_example)


def aggregate(domain: str, per_example: list[dict]) -> dict:
    """Benchmark metrics over score_example results.

    `count` and `invalid_count`, then for each metric M: M (a fraction), `M_ci_lower`, `M_ci_upper`, `M_pm`
    (the half-width of the 95% interval), `M_successes` and `M_total` (what M counts: examples for a rate,
    squares for a square metric). Shell: `accuracy` (Wilson). Chess: `accuracy` (per square, clustered by
    example), `exact_match`, `exact_board_match`, `legal_board_rate` (Wilson), `changed_square_accuracy`
    (clustered). Degenerate cases as rewards.confidence states them: None for "no value" or "no interval".
    """
    _check_domain(domain)
    per_example = list(per_example)
    n = len(per_example)
    summary = {"count": n, "invalid_count": sum(not ex.get("valid") for ex in per_example)}
    if domain == "shell":
        summary.update(rate_metric("accuracy", _hits(per_example, "accuracy"), n))
        return summary
    squares = [round(64 * float(ex.get("accuracy") or 0.0)) for ex in per_example]
    summary.update(clustered_metric("accuracy", squares, [64] * n))
    for name, key in (("exact_match", "exact_match"), ("exact_board_match", "exact_board_match"),
                      ("legal_board_rate", "legal_board")):
        summary.update(rate_metric(name, _hits(per_example, key), n))
    summary.update(clustered_metric(
        "changed_square_accuracy",
        [int(ex.get("changed_correct") or 0) for ex in per_example],
        [int(ex.get("changed_total") or 0) for ex in per_example]))
    return summary
