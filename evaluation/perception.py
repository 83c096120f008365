"""Cascaded inference: read each image action back as text, then track the perceived actions as text."""

from __future__ import annotations

import hashlib
import re

from rewards.confidence import rate_metric

_UCI = re.compile(r"\b([a-h][1-8])\s*(?:-|to|\s)?\s*([a-h][1-8])([qrbn])?\b", re.IGNORECASE)
_SWAP = re.compile(r"\b([1-3])\s*(?:swap|swaps|swapped|and|with|<->|-|,)\s*([1-3])\b", re.IGNORECASE)


def parse_perceived_action(domain: str, response: str) -> str | None:
    """The action a perception response names (`e2e4`, `e7e8q`, `1 swap 3`), or None."""
    text = response or ""
    if domain == "chess":
        found = _UCI.findall(text)
        if len(found) != 1:
            return None
        start, end, promotion = found[0]
        return (start + end + promotion).lower()
    found = _SWAP.findall(text)
    pairs = {tuple(sorted((int(a), int(b)))) for a, b in found if a != b}
    if len(pairs) != 1:
        return None
    low, high = pairs.pop()
    return f"{low} swap {high}"


def fallback_action_text(response: str) -> str:
    """What an unreadable perception answer contributes to the cascaded prompt: its first line, short."""
    lines = (response or "").strip().splitlines()
    return lines[0].strip()[:40] if lines else ""


def image_digest(image) -> str:
    """Identical images are perceived once (greedy decoding gives them the same answer)."""
    digest = hashlib.sha1(f"{image.mode}{image.size}".encode())
    digest.update(image.tobytes())
    return digest.hexdigest()


def perception_summary(records: list[dict]) -> dict:
    """Fraction of image actions read correctly over the finished cascaded records, with a Wilson interval; for
    chess also the from-square and the to-square read correctly, each on its own (an unreadable answer misses both)."""
    items = [item for record in records for item in record.get("perception", [])]
    summary = rate_metric("perception_accuracy", sum(bool(item["correct"]) for item in items), len(items))
    summary["perception_count"] = len(items)
    if items and all(re.fullmatch(r"[a-h][1-8][a-h][1-8][qrbn]?", item["action"]) for item in items):
        for name, part in (("from", slice(0, 2)), ("to", slice(2, 4))):
            hits = sum(bool(item["perceived"]) and item["perceived"][part] == item["action"][part] for item in items)
            summary.update(rate_metric(f"perception_{name}_square_accuracy", hits, len(items)))
    return summary
