"""GRPO reward functions with TRL's signature: f(completions, **columns) -> list[float].

The ground truth comes in the `final_state` column (chess: a FEN string; shell: an int or a digit
string), read as the evaluator reads it (rewards.scoring.read_state). Answers are parsed by the evaluator's
rules (rewards.parsing), so a reward is exactly the score the evaluator gives the completion. Every function
returns one float in [0, 1] per completion and never raises: a missing, malformed or unparseable answer or
target gives 0.0.
"""

from collections.abc import Mapping
from itertools import islice

from .fen import cached, fen_squares, matching_squares
from .parsing import parse_chess_answer, parse_shell_answer
from .scoring import SHELL_CHOICES, read_state, shell_target


def _column(values, n: int) -> list:
    """A dataset column as a list of n values (a scalar is repeated; missing entries are None)."""
    if values is None or isinstance(values, (str, bytes, Mapping)):
        return [values] * n
    try:
        values = list(islice(values, n))  # a column longer than the batch is not read past it
    except TypeError:
        return [values] * n
    return values + [None] * (n - len(values))


def _each(completions, columns, score) -> list[float]:
    try:
        completions = list(completions)
    except Exception:
        return []
    n = len(completions)
    try:
        columns = [_column(c, n) for c in columns]
    except Exception:
        columns = [[None] * n for _ in columns]
    rewards = []
    for i, completion in enumerate(completions):
        try:
            value = float(score(completion, *(c[i] for c in columns)))
        except Exception:
            value = 0.0
        rewards.append(value if 0.0 <= value <= 1.0 else 0.0)
    return rewards


def _chess_score(completion, target) -> float:
    prediction = parse_chess_answer(completion)
    if prediction is None:
        return 0.0
    target_board = _target_squares(target) if isinstance(target, str) else fen_squares(read_state(target))
    if target_board is None:
        return 0.0
    return matching_squares(fen_squares(prediction), target_board) / 64


@cached()
def _target_squares(target: str) -> str | None:
    """The 64 squares of a chess target as the evaluator reads it (cached: a GRPO group shares its target)."""
    return fen_squares(read_state(target))


def _shell_score(completion, target) -> float:
    prediction = parse_shell_answer(completion, SHELL_CHOICES)
    return float(prediction is not None and prediction == shell_target(target))


def infer_domain(final_state) -> str | None:
    """"chess" for a FEN-like target, "shell" for a shell target, None when neither."""
    if isinstance(final_state, str) and "/" in final_state:
        return "chess"
    if shell_target(final_state) is not None:
        return "shell"
    return None


def _format_score(completion, target) -> float:
    domain = infer_domain(target)
    chess_ok = domain in ("chess", None) and parse_chess_answer(completion) is not None
    shell_ok = domain in ("shell", None) and parse_shell_answer(
        completion, SHELL_CHOICES, require_marker=True) is not None
    return float(chess_ok or shell_ok)


def chess_per_square(completions, final_state=None, **kwargs) -> list[float]:
    """Share of the 64 squares the predicted board gets right (R_chess); 0.0 without a valid FEN answer."""
    return _each(completions, [final_state], _chess_score)


def shell_binary(completions, final_state=None, **kwargs) -> list[float]:
    """1.0 when the predicted shell equals final_state (R_shell), else 0.0."""
    return _each(completions, [final_state], _shell_score)


def format_reward(completions, final_state=None, **kwargs) -> list[float]:
    """1.0 when the completion gives its answer in the asked format and the evaluator's parser reads it.

    The domain of each example is read from its final_state: a string with "/" is a chess FEN, an int
    or digit string a shell position; with no usable final_state either parser may accept. Chess needs
    a "final answer" line with exactly one valid FEN (all the chess parser reads); shell needs the
    evaluator's `final answer:` marker followed by a valid choice (a bare "2" with no marker is read by
    shell_binary, but it is not the "FINAL ANSWER: ..." the prompts ask for). So format is 1.0 only where
    the domain's parser finds an answer, and never for a sentence that merely mentions a number.
    """
    return _each(completions, [final_state], _format_score)


format_reward.__name__ = "format"  # TRL logs each reward under its function's name
