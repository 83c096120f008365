"""Real games from a PGN file (.pgn, .pgn.bz2, .pgn.gz, .pgn.zst), streamed one game at a time."""

from __future__ import annotations

import bz2
import gzip
import io
import os
from dataclasses import dataclass, field
from typing import Iterator

import chess
import chess.pgn

from data_gen.errors import DataGenError

SUFFIXES = (".pgn", ".pgn.bz2", ".pgn.gz", ".pgn.zst", ".bz2", ".gz", ".zst")


@dataclass
class PgnCounts:
    """Games read from the file, and why the skipped ones were skipped."""

    read: int = 0
    malformed: int = 0
    too_short: int = 0
    extra: dict = field(default_factory=dict)


def check_pgn_path(path: str) -> None:
    if not os.path.isfile(path):
        raise DataGenError(f"PGN file not found: {path}")
    if not path.lower().endswith(SUFFIXES):
        raise DataGenError(f"unsupported PGN file {path!r} (expected .pgn, .pgn.bz2, .pgn.gz or .pgn.zst)")


def open_pgn_text(path: str) -> io.TextIOBase:
    """A text stream over the (decompressed) PGN file."""
    check_pgn_path(path)
    lower = path.lower()
    if lower.endswith(".bz2"):
        return io.TextIOWrapper(bz2.open(path, "rb"), encoding="utf-8", errors="replace")
    if lower.endswith(".gz"):
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8", errors="replace")
    if lower.endswith(".zst"):
        import zstandard

        raw = zstandard.ZstdDecompressor().stream_reader(open(path, "rb"), closefd=True)
        return io.TextIOWrapper(raw, encoding="utf-8", errors="replace")
    return open(path, encoding="utf-8", errors="replace")


def iter_games(path: str, min_plies: int, counts: PgnCounts) -> Iterator[tuple[chess.Board, list[chess.Move]]]:
    """(starting board, mainline moves) of each usable game, skipping malformed and too-short ones."""
    with open_pgn_text(path) as handle:
        while True:
            try:
                game = chess.pgn.read_game(handle)
            except (ValueError, UnicodeDecodeError):
                counts.read += 1
                counts.malformed += 1
                continue
            if game is None:
                return
            counts.read += 1
            if game.errors:
                counts.malformed += 1
                continue
            try:
                board = game.board()
                moves = list(game.mainline_moves())
            except ValueError:
                counts.malformed += 1
                continue
            if len(moves) < min_plies:
                counts.too_short += 1
                continue
            yield board, moves
