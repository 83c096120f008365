"""Writes that never leave a half-written file: the new content goes to a sibling file, then replaces the old."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def replacing(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary sibling of the file `path` (same suffix) to write; it replaces `path` in one step when the block
    ends, and is removed if the block raises: readers see the old file or the new one, never half of one."""
    path = Path(path)
    temporary = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


@contextlib.contextmanager
def replacing_folder(path: str | os.PathLike) -> Iterator[Path]:
    """A new, empty sibling folder of `path` to fill; when the block ends it takes the place of `path` (an old
    folder there is removed only once the new one is in place), and it is removed if the block raises."""
    path = Path(path)
    staging = path.parent / f".{path.name}.tmp-{uuid.uuid4().hex[:8]}"
    staging.mkdir()
    try:
        yield staging
        if path.exists():
            old = path.parent / f".{path.name}.old-{uuid.uuid4().hex[:8]}"
            os.replace(path, old)
            os.replace(staging, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, path)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def write_atomic(path: str | os.PathLike, data: str | bytes) -> Path:
    """Replace `path` with `data` (text is UTF-8) in one step: readers see the old file or the new one."""
    payload = data.encode("utf-8") if isinstance(data, str) else data
    with replacing(path) as temporary:
        with open(temporary, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
    return Path(path)


def write_json(path: str | os.PathLike, value, *, indent: int | None = 2) -> Path:
    """`value` as JSON (non-ASCII kept as is), atomically."""
    return write_atomic(path, json.dumps(value, indent=indent, ensure_ascii=False) + "\n")


def write_jsonl(path: str | os.PathLike, records) -> Path:
    """One JSON object per line, atomically (for rewriting a log; appending stays the caller's)."""
    return write_atomic(path, "".join(json.dumps(record, ensure_ascii=False) + "\n" for record in records))


class CorruptFileError(ValueError):
    """A JSONL log that is unreadable somewhere other than its last line."""


def read_jsonl(path: str | os.PathLike, is_record=None, what: str = "record") -> tuple[list, bool]:
    """The records of a JSONL file in order, and whether its last line was cut short (a crash mid-write).

    A last line that is not valid JSON, or that lacks its newline, is a cut write and is left out; an unreadable
    line anywhere else, or a line `is_record(value)` rejects, raises CorruptFileError naming the line. A missing
    file has no records.
    """
    path = Path(path)
    if not path.exists():
        return [], False
    lines = path.read_bytes().split(b"\n")
    complete, tail = lines[:-1], lines[-1]  # tail is b"" when the file ends with a newline
    records = []
    for number, line in enumerate(complete, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            if number == len(complete) and not tail.strip():
                return records, True
            raise CorruptFileError(f"{path}: line {number} is not valid JSON (corrupt file; fix or delete it)") from None
        if is_record is not None and not is_record(record):
            raise CorruptFileError(f"{path}: line {number} is not a {what} (corrupt file; fix or delete it)")
        records.append(record)
    return records, bool(tail.strip())
