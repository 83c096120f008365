"""The MET-Bench row schema, and the one truncation/selection rule every consumer uses."""

from __future__ import annotations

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


def select_prefixes(rows: Iterable[dict], num_actions: int, limit: int | None) -> list[dict]:
    """The official selection: walk rows in order, truncate, skip repeated prefixes, stop at `limit`."""
    selected, seen = [], set()
    for row in rows:
        if limit is not None and len(selected) >= limit:
            break
        short = truncate_row(row, num_actions)
        key = trajectory_key(short)
        if key in seen:
            continue
        seen.add(key)
        selected.append(short)
    if limit is not None and len(selected) < limit:
        raise ValueError(f"only {len(selected)} unique {num_actions}-action prefixes exist, fewer than the {limit} asked for")
    return selected
