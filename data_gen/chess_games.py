"""Chess trajectories: states are the FENs python-chess gives after each UCI move."""

from __future__ import annotations

from typing import Sequence

import chess


def replay(initial_fen: str, actions: Sequence[str]) -> list[str]:
    """States after each move, from `initial_fen`; ValueError on an illegal or malformed move."""
    board = chess.Board(initial_fen)
    states = [board.fen()]
    for i, uci in enumerate(actions):
        try:
            move = chess.Move.from_uci(uci)
        except (chess.InvalidMoveError, ValueError):
            raise ValueError(f"action {i} {uci!r} is not a UCI move") from None
        if not board.is_legal(move):
            raise ValueError(f"action {i} {uci!r} is illegal in {board.fen()}")
        board.push(move)
        states.append(board.fen())
    return states


def trajectory_from_moves(board: chess.Board, moves: Sequence[chess.Move]) -> tuple[str, list[str], list[str]]:
    """(initial FEN, UCI actions, states) for `moves` played from `board` (left unchanged)."""
    board = board.copy(stack=False)
    states = [board.fen()]
    for move in moves:
        board.push(move)
        states.append(board.fen())
    return states[0], [m.uci() for m in moves], states


def per_square_agreement(fen_a: str, fen_b: str) -> float:
    """Fraction of the 64 squares holding the same piece (or both empty) in two positions."""
    a, b = chess.Board(fen_a), chess.Board(fen_b)
    same = sum(a.piece_at(sq) == b.piece_at(sq) for sq in chess.SQUARES)
    return same / 64
