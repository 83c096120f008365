"""The MET-Bench row schema, and the one truncation/selection rule every consumer uses."""

from __future__ import annotations

import hashlib
import json
from numbers import Integral
from typing import Iterable

import datasets

from common.constants import DOMAINS

COLUMNS = ("example_id", "initial_state", "actions", "image_actions", "states", "final_state")
TEXT_COLUMNS = tuple(c for c in COLUMNS if c != "image_actions")
SPLITS = ("train", "validation", "test")
MAX_ACTIONS = 100


def check_domain(domain: str) -> str:
    if domain not in DOMAINS:
        from data_gen.errors import DataGenError

        raise DataGenError(f"unknown domain {domain!r} (choose from {', '.join(DOMAINS)})")
    return domain


def features_for(domain: str, with_images: bool) -> datasets.Features:
    """Arrow features of a stored row; lazy datasets store no `image_actions` column."""
    state = datasets.Value("string") if domain == "chess" else datasets.Value("int64")
    columns = {
        "example_id": datasets.Value("string"),
        "initial_state": state,
        "actions": datasets.List(datasets.Value("string")),
        "image_actions": datasets.List(datasets.Image()),
        "states": datasets.List(state),
        "final_state": state,
    }
    if not with_images:
        del columns["image_actions"]
    return datasets.Features(columns)


def trajectory_key(row: dict) -> tuple:
    """What makes two rows the same trajectory: the initial state and the action sequence."""
    return (row["initial_state"], tuple(row["actions"]))


def truncate_row(row: dict, num_actions: int) -> dict:
    """A new row holding the first `num_actions` actions, `num_actions + 1` states and the matching target."""
    if num_actions < 0:
        raise ValueError(f"num_actions must be >= 0, got {num_actions}")
    actions = list(row["actions"])
    if len(actions) < num_actions:
        raise ValueError(
            f"row {row.get('example_id')!r} has {len(actions)} actions, fewer than the {num_actions} asked for"
        )
    out = dict(row)
    out["actions"] = actions[:num_actions]
    if "image_actions" in row and row["image_actions"] is not None:
        out["image_actions"] = list(row["image_actions"])[:num_actions]
    out["states"] = list(row["states"])[: num_actions + 1]
    out["final_state"] = out["states"][num_actions]
    return out


def prefix_fingerprint(initial_state, actions) -> str:
    """SHA-256 (hex) of the JSON of `[initial_state, actions]`: the identity of a selected (truncated) row.

    The JSON is exactly `json.dumps([initial_state, list(actions)])` with Python's defaults (ASCII only,
    separators ", " and ": "), encoded as UTF-8: `[2, ["1 swap 2", "2 swap 3"]]` for a shell row,
    `["rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR w KQkq - 0 1", ["e2e4"]]` for a chess one. The state is
    written as stored (an int for shell, the FEN string for chess); integer types of other libraries as ints.
    """
    if isinstance(initial_state, Integral) and not isinstance(initial_state, bool):
        initial_state = int(initial_state)
    text = json.dumps([initial_state, [str(action) for action in actions]])
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def select_prefix_rows(rows: Iterable[dict], num_actions: int, limit: int | None) -> list[tuple[int, dict]]:
    """The official selection with each row's position in `rows`: walk rows in order, truncate, skip repeated
    prefixes, stop at `limit`; fail when fewer than `limit` unique prefixes exist."""
    selected, seen = [], set()
    for position, row in enumerate(rows):
        if limit is not None and len(selected) >= limit:
            break
        short = truncate_row(row, num_actions)
        key = trajectory_key(short)
        if key in seen:
            continue
        seen.add(key)
        selected.append((position, short))
    if limit is not None and len(selected) < limit:
        raise ValueError(f"only {len(selected)} unique {num_actions}-action prefixes exist, fewer than the {limit} asked for")
    return selected


def select_prefixes(rows: Iterable[dict], num_actions: int, limit: int | None) -> list[dict]:
    """The official selection: walk rows in order, truncate, skip repeated prefixes, stop at `limit`."""
    return [row for _, row in select_prefix_rows(rows, num_actions, limit)]


def balance_openings(rows: list[dict], limit: int) -> list[dict]:
    """Up to `limit` rows drawn in turn from each opening (initial state and first action), each in split order.

    A model that always slips on one opening scores a check's share of that opening: in split order a small
    sample may hold it at half its share of the test split, or not at all.
    """
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((str(row["initial_state"]), str(row["actions"][0]) if row["actions"] else ""), []).append(row)
    queues = list(groups.values())
    selected: list[dict] = []
    for depth in range(max((len(queue) for queue in queues), default=0)):
        for queue in queues:
            if depth < len(queue) and len(selected) < limit:
                selected.append(queue[depth])
    return selected
