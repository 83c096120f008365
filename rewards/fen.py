"""FEN checks and board comparison.

accepts_fen() gives exactly python-chess's answer to "does chess.Board(fen) raise?", but checks ASCII
strings with string operations instead of building a board (building one costs about 100 us, and a
GRPO step scores thousands of answers). Non-ASCII strings are handed to python-chess itself.
Results are cached: GRPO scores many identical answers and targets.
"""

import re
from functools import lru_cache

import chess

# a8, b8, ..., h1: the order in which a FEN lists squares (python-chess 1.x named it SQUARES_180)
FEN_ORDER = tuple(chess.square_mirror(square) for square in chess.SQUARES)
_CACHE_SIZE = 1 << 16

# Piece placement -> 64 characters (a8..h8, a7..h7, ..., a1..h1; "." for an empty square).
_EXPAND = {ord(str(n)): "." * n for n in range(1, 9)}
_EXPAND[ord("~")] = None  # python-chess's promoted-piece marker: the square holds the piece either way

_ROW_CHARS = frozenset("12345678pnbrqkPNBRQK~")
# python-chess rejects two digits in a row and a "~" that does not follow a piece.
_ROW_FORBIDDEN = re.compile(r"[1-8]{2}|(?<![pnbrqkPNBRQK])~")
_SQUARE_NAMES = frozenset(chess.SQUARE_NAMES)
_CACHED = []


def cached(maxsize: int = _CACHE_SIZE):
    """functools.lru_cache that clear_caches() also empties."""
    def decorate(function):
        wrapped = lru_cache(maxsize=maxsize)(function)
        _CACHED.append(wrapped)
        return wrapped
    return decorate


def _board_accepts(fen: str) -> bool:
    try:
        chess.Board(fen)
    except Exception:
        return False
    return True


@cached(maxsize=4096)
def _row_squares(row: str) -> str | None:
    """One ASCII rank of a placement field as 8 characters, or None when python-chess rejects it."""
    if not _ROW_CHARS.issuperset(row) or _ROW_FORBIDDEN.search(row):
        return None
    squares = row.translate(_EXPAND)
    return squares if len(squares) == 8 else None


def _ascii_placement_squares(placement: str) -> str | None:
    rows = placement.split("/")
    if len(rows) != 8:
        return None
    squares = [_row_squares(row) for row in rows]
    return None if None in squares else "".join(squares)


def _clock_ok(field: str) -> bool:
    try:
        return int(field) >= 0  # int() as python-chess calls it: "+3" and "1_0" pass
    except ValueError:
        return False


@cached()
def accepts_fen(fen: str) -> bool:
    """True when chess.Board(fen) raises nothing (1 to 6 whitespace-separated fields)."""
    if not isinstance(fen, str):
        return False
    if not fen.isascii():
        return _board_accepts(fen)
    fields = fen.split()
    if not 1 <= len(fields) <= 6 or _ascii_placement_squares(fields[0]) is None:
        return False
    turn, castling, ep, halfmove, fullmove = (fields[1:] + [None] * 5)[:5]
    return ((turn is None or turn in ("w", "b"))
            and (castling is None or chess.FEN_CASTLING_REGEX.match(castling) is not None)
            and (ep is None or ep == "-" or ep in _SQUARE_NAMES)
            and (halfmove is None or _clock_ok(halfmove))
            and (fullmove is None or _clock_ok(fullmove)))


@cached()
def canonical_fen(fen: str) -> str | None:
    """python-chess's own FEN of the position (`chess.Board(fen).fen()`), or None when it rejects `fen`.

    Exact FEN compares these: an en-passant square with no legal capture, castling rights the position no
    longer allows, or clocks written `00` do not tell two FENs apart.
    """
    if not isinstance(fen, str) or not accepts_fen(fen):
        return None
    try:
        return chess.Board(fen).fen()
    except Exception:
        return None


@cached()
def is_legal_position(fen: str) -> bool:
    """True when python-chess reports the position valid (board.is_valid())."""
    try:
        return chess.Board(fen).is_valid()
    except Exception:
        return False


@cached()
def placement_squares(placement: str) -> str | None:
    """The 64 squares of a piece-placement field as a string, or None when python-chess rejects it."""
    if placement.isascii():
        return _ascii_placement_squares(placement)
    # python-chess reads some non-ASCII letters as pieces (the Kelvin sign is a king): ask it.
    try:
        board = chess.BaseBoard(placement)
    except Exception:
        return None
    return "".join(piece.symbol() if (piece := board.piece_at(sq)) else "." for sq in FEN_ORDER)


def fen_squares(fen) -> str | None:
    """The 64 squares of a full FEN's placement field, or None when python-chess rejects the FEN."""
    return _fen_squares(fen) if isinstance(fen, str) else None


@cached()
def _fen_squares(fen: str) -> str | None:
    if not accepts_fen(fen):
        return None
    return placement_squares(fen.split()[0])


@cached()
def matching_squares(predicted: str, target: str) -> int:
    """How many of the 64 squares hold the same thing in two 64-character (ASCII) boards."""
    if predicted == target:
        return 64
    # XOR the two boards as integers: every equal square becomes a zero byte.
    difference = int.from_bytes(predicted.encode("ascii"), "big") ^ int.from_bytes(target.encode("ascii"), "big")
    return difference.to_bytes(64, "big").count(0)


def clear_caches() -> None:
    """Forget every cached result (for measurements that start cold)."""
    for function in _CACHED:
        function.cache_clear()
