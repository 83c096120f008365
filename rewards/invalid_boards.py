"""Where a chess answer that the evaluator rejects first writes a rank that is not eight squares wide.

An `update` step writes each rank its move changes, old then new (`d2d3 P: 2 PPPPPPPP -> PPP1PPPP, 3 5N2 ->
3PN2`), and the answer then writes the final FEN from the latest version of every rank. Adding a piece to a rank
that already holds one means splitting a run of empty squares (`5N2` -> `3P1N2`); a rank of the wrong width
makes the whole board unreadable, and the answer scores 0 on every square. The causes, for answers whose
`scores.valid` is false, checked in this order:

- `step`: a rank that a step writes (old or new) is not 8 squares wide;
- `final`: every rank the steps write is 8 wide, but the placement on the last `FINAL ANSWER` line that holds
  one (its first token with a `/`) is not 8 ranks of 8 squares: the answer put the board together wrong;
- `no_answer`: no `FINAL ANSWER` line holds a placement;
- `other`: the placement is 8 x 8, and the evaluator rejects the answer for something else (another field, two
  FENs on the line).
"""

from __future__ import annotations

import re

from .parsing import _marker_lines_from_bottom, answer_tokens
from .text import completion_text

CAUSES = ("step", "final", "no_answer", "other")

_RANK = "[1-8pnbrqkPNBRQK]+"
_RANK_EDIT = re.compile(rf"(?<![^\s,:])[1-8] ({_RANK}) -> ({_RANK})(?![^\s,])")


def rank_width(rank: str) -> int:
    """Squares a FEN rank covers: each digit its value, each piece one."""
    return sum(int(c) if c.isdigit() else 1 for c in rank)


def _final_placement(text: str) -> str | None:
    """The first token with a `/` on the last marker line that holds one, the lines cut as the evaluator cuts them."""
    for line in _marker_lines_from_bottom(text):
        for token in answer_tokens(line):
            if "/" in token:
                return token
    return None


def invalid_cause(response) -> str:
    """The cause (one of CAUSES) of a rejected answer; meaningful only for answers the evaluator rejects."""
    text = completion_text(response) or ""
    if any(rank_width(rank) != 8 for edit in _RANK_EDIT.findall(text) for rank in edit):
        return "step"
    placement = _final_placement(text)
    if placement is None:
        return "no_answer"
    ranks = placement.split("/")
    if len(ranks) != 8 or any(rank_width(rank) != 8 for rank in ranks):
        return "final"
    return "other"


def invalid_causes(records: list[dict]) -> dict[str, int]:
    """How many of the records the evaluator rejected (`scores.valid` false) have each cause, and `invalid`, their
    number."""
    counts = dict.fromkeys(CAUSES, 0)
    rejected = [r for r in records if not (r.get("scores") or {}).get("valid", True)]
    for record in rejected:
        counts[invalid_cause(record.get("response"))] += 1
    return {"invalid": len(rejected), **counts}
