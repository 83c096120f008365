"""How well a step-by-step answer restates the actions it tracks: reading apart from tracking.

A step's action stands at the start of its line in every demonstration style: `Move i: x swap y, ...`
(transcribe), `x swap y: ball a -> b` (update), `Move i: [ball under shell a; ]image i: [green shells are ]x and y,
so x swap y ...` (the numbered-update styles); chess `MOVE_i: e2e4, ...` (transcribe) and `e2e4 P: ...` (update).
The k-th such line is step k.
"""

from __future__ import annotations

import re

_STEP = {"shell": re.compile(r"^(?:Move \d+: )?(?:[^\n]*?image \d+: [^\n]*?so )?([1-3] swap [1-3])\b", re.MULTILINE),
         "chess": re.compile(r"^(?:MOVE_\d+: )?([a-h][1-8][a-h][1-8][qrbn]?)\b", re.MULTILINE)}


def restated_actions(response: str, domain: str) -> list[str]:
    """The actions the answer's steps restate, in step order."""
    return _STEP[domain].findall(response or "")


def actions_restated_right(response: str, actions: list[str] | None, domain: str) -> int:
    """How many of `actions` the answer restates right at their own step."""
    return _right_at_their_step(restated_actions(response, domain), actions)


def _right_at_their_step(steps: list[str], actions: list[str] | None) -> int:
    return sum(i < len(steps) and steps[i] == action for i, action in enumerate(actions or []))


def transcription_by_position(records: list[dict], domain: str) -> list[float | None]:
    """Per action position (0-based), the share of records whose step at that position restates it right; None
    where no record has an action there."""
    hits: list[int] = []
    counts: list[int] = []
    for record in records:
        steps = restated_actions(record.get("response"), domain)
        for i, action in enumerate(record.get("actions") or []):
            if i == len(counts):
                hits.append(0)
                counts.append(0)
            counts[i] += 1
            hits[i] += i < len(steps) and steps[i] == action
    return [hit / count if count else None for hit, count in zip(hits, counts)]


def transcription_rate(records: list[dict], domain: str) -> float | None:
    """Share of actions the answers restate correctly at their own step: how well the model reads the actions in
    context, apart from tracking the state through them. None when no answer restates any."""
    correct = total = restated = 0
    for record in records:
        steps = restated_actions(record.get("response"), domain)
        restated += bool(steps)
        total += len(record.get("actions") or [])
        correct += _right_at_their_step(steps, record.get("actions"))
    return correct / total if total and restated else None
