"""Writes that never leave a half-written file: the new content goes to a sibling file, then replaces the old."""

from __future__ import annotations

import json
import os
from pathlib import Path


def write_atomic(path: str | os.PathLike, data: str | bytes) -> Path:
    """Replace `path` with `data` (text is UTF-8) in one step: readers see the old file or the new one."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    payload = data.encode("utf-8") if isinstance(data, str) else data
    try:
        with open(temporary, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()
    return path


def write_json(path: str | os.PathLike, value, *, indent: int | None = 2) -> Path:
    """`value` as JSON (non-ASCII kept as is), atomically."""
    return write_atomic(path, json.dumps(value, indent=indent, ensure_ascii=False) + "\n")


def write_jsonl(path: str | os.PathLike, records) -> Path:
    """One JSON object per line, atomically (for rewriting a log; appending stays the caller's)."""
    return write_atomic(path, "".join(json.dumps(record, ensure_ascii=False) + "\n" for record in records))
