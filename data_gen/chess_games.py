"""Chess trajectories: states are the FENs python-chess gives after each UCI move."""

from __future__ import annotations

from typing import Sequence

import chess


def start_board(fen: str) -> chess.Board:
    return chess.Board() if fen == chess.STARTING_FEN else chess.Board(fen)  # skip parsing the usual start


def play_uci(board: chess.Board, actions: Sequence[str], on_push=None) -> chess.Board:
    """Play `actions` on `board` (returned); ValueError on an illegal or malformed move.

    `on_push(i, board)` is called after each move.
    """
    for i, uci in enumerate(actions):
        try:
            move = chess.Move.from_uci(uci)
        except (chess.InvalidMoveError, ValueError):
            raise ValueError(f"action {i} {uci!r} is not a UCI move") from None
        if not board.is_legal(move):
            raise ValueError(f"action {i} {uci!r} is illegal in {board.fen()}")
        board.push(move)
        if on_push is not None:
            on_push(i, board)
    return board


def replay(initial_fen: str, actions: Sequence[str]) -> list[str]:
    """States after each move, from `initial_fen`; ValueError on an illegal or malformed move."""
    board = start_board(initial_fen)
    states = [board.fen()]
    play_uci(board, actions, on_push=lambda i, b: states.append(b.fen()))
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
    a, b = chess.BaseBoard(fen_a.split(" ", 1)[0]), chess.BaseBoard(fen_b.split(" ", 1)[0])
    differ = a.occupied_co[chess.WHITE] ^ b.occupied_co[chess.WHITE]  # a square differs in colour or piece type
    for piece_type in chess.PIECE_TYPES:
        differ |= a.pieces_mask(piece_type, chess.WHITE) ^ b.pieces_mask(piece_type, chess.WHITE)
        differ |= a.pieces_mask(piece_type, chess.BLACK) ^ b.pieces_mask(piece_type, chess.BLACK)
    return (64 - chess.popcount(differ)) / 64
