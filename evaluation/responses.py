"""One JSONL file of responses per setting: appended and flushed per batch, resumable, repairable."""

from __future__ import annotations

import json
import os
from pathlib import Path

from common.files import CorruptFileError, read_jsonl, write_atomic


class ResponseFileError(ValueError):
    """A responses file is corrupt somewhere other than its last line."""


def is_response_record(value) -> bool:
    index = value.get("index") if isinstance(value, dict) else None
    return isinstance(index, int) and not isinstance(index, bool) and index >= 0 and "example_id" in value


def read_records(path: Path) -> tuple[list[dict], bool]:
    """Records in file order and whether the last line was truncated (a crash mid-write).

    A last line that is not valid JSON, or that lacks its newline, is a truncated write and is dropped.
    Any other unreadable line, or a line that is not a response record (an example_id and a whole-number index),
    raises ResponseFileError.
    """
    try:
        return read_jsonl(path, is_response_record, "response record (with an example_id and a whole-number index)")
    except CorruptFileError as error:
        raise ResponseFileError(str(error)) from None


def latest_by_index(records: list[dict]) -> dict[int, dict]:
    """Later records (retries) replace earlier ones for the same example."""
    return {int(record["index"]): record for record in records}


class ResponseStore:
    """Responses of one setting. Call `load()` first: it validates and, if asked, repairs the file."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._truncated = False
        self.records: dict[int, dict] = {}

    def load(self) -> dict[int, dict]:
        records, self._truncated = read_records(self.path)
        self.records = latest_by_index(records)
        return self.records

    @property
    def needs_repair(self) -> bool:
        return self._truncated

    def repair(self) -> None:
        """Drop a truncated last line (the examples on it are generated again)."""
        if not self._truncated:
            return
        data = self.path.read_bytes()
        if not data.endswith(b"\n"):
            keep = data[: data.rfind(b"\n") + 1]
        else:  # the last complete line is the unreadable one
            body = data[:-1]
            keep = body[: body.rfind(b"\n") + 1]
        self._rewrite_bytes(keep)
        self._truncated = False

    def finished(self) -> dict[int, dict]:
        return {index: record for index, record in self.records.items() if record.get("finished")}

    def append(self, records: list[dict]) -> None:
        """Append and flush to disk, so a crash loses at most the batch in flight."""
        if not records:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", encoding="utf-8") as handle:
            for record in records:
                handle.write(json.dumps(record, ensure_ascii=False) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        for record in records:
            self.records[int(record["index"])] = record

    def rewrite(self, records: list[dict]) -> None:
        """Replace the file atomically with `records` (one per example)."""
        payload = "".join(json.dumps(record, ensure_ascii=False) + "\n" for record in records)
        self._rewrite_bytes(payload.encode("utf-8"))
        self.records = latest_by_index(records)

    def _rewrite_bytes(self, data: bytes) -> None:
        write_atomic(self.path, data)
