"""The built-in chess source: seeded random legal games biased toward how people play.

No file is needed. Each game follows a random prefix of a small opening book of common lines, then
picks each move at random with weights that prefer captures (more for bigger captures and cheaper
capturing pieces), castling, developing knights and bishops, and central pawn pushes, and that
avoid early queen and king walks, retreats to the back rank, moving the same piece again and
stepping onto squares an enemy pawn attacks.

How its positions differ from real games: there is no search or tactics, so blunders that a
player would never make (hanging pieces, missing mates) are common and material is traded more
randomly; opening variety beyond the book is wider and less theory-like; there are no
time-trouble or endgame-technique patterns. Ten plies from the standard position change about as
many squares as real games do (the game-start per-square baseline is close to the published 74.9%),
which is what the benchmark's difficulty depends on most.
"""

from __future__ import annotations

import random

import chess

# Common opening lines (UCI); each game follows a random prefix of one of them.
OPENING_BOOK = (
    "e2e4 e7e5 g1f3 b8c6 f1b5 a7a6 b5a4 g8f6 e1g1 f8e7",
    "e2e4 e7e5 g1f3 b8c6 f1c4 f8c5 c2c3 g8f6 d2d3 d7d6",
    "e2e4 e7e5 g1f3 b8c6 d2d4 e5d4 f3d4 g8f6 d4c6 b7c6",
    "e2e4 e7e5 g1f3 g8f6 f3e5 d7d6 e5f3 f6e4 d2d4 d6d5",
    "e2e4 c7c5 g1f3 d7d6 d2d4 c5d4 f3d4 g8f6 b1c3 a7a6",
    "e2e4 c7c5 g1f3 b8c6 d2d4 c5d4 f3d4 g8f6 b1c3 e7e5",
    "e2e4 c7c5 b1c3 b8c6 g2g3 g7g6 f1g2 f8g7 d2d3 d7d6",
    "e2e4 e7e6 d2d4 d7d5 b1c3 g8f6 c1g5 f8e7 e4e5 f6d7",
    "e2e4 c7c6 d2d4 d7d5 b1c3 d5e4 c3e4 c8f5 e4g3 f5g6",
    "e2e4 d7d5 e4d5 d8d5 b1c3 d5a5 d2d4 g8f6 g1f3 c8f5",
    "e2e4 d7d6 d2d4 g8f6 b1c3 g7g6 g1f3 f8g7 f1e2 e8g8",
    "d2d4 d7d5 c2c4 e7e6 b1c3 g8f6 c1g5 f8e7 e2e3 e8g8",
    "d2d4 d7d5 c2c4 c7c6 g1f3 g8f6 b1c3 d5c4 a2a4 c8f5",
    "d2d4 d7d5 c2c4 d5c4 g1f3 g8f6 e2e3 e7e6 f1c4 c7c5",
    "d2d4 g8f6 c2c4 e7e6 b1c3 f8b4 e2e3 e8g8 f1d3 d7d5",
    "d2d4 g8f6 c2c4 g7g6 b1c3 f8g7 e2e4 d7d6 g1f3 e8g8",
    "d2d4 g8f6 c2c4 e7e6 g1f3 b7b6 g2g3 c8b7 f1g2 f8e7",
    "d2d4 g8f6 g1f3 g7g6 c1f4 f8g7 e2e3 d7d6 h2h3 e8g8",
    "d2d4 f7f5 g2g3 g8f6 f1g2 g7g6 g1f3 f8g7 e1g1 e8g8",
    "c2c4 e7e5 b1c3 g8f6 g1f3 b8c6 g2g3 d7d5 c4d5 f6d5",
    "c2c4 g8f6 b1c3 e7e6 e2e4 d7d5 e4e5 d5d4 e5f6 d4c3",
    "g1f3 d7d5 g2g3 g8f6 f1g2 c7c6 e1g1 c8g4 d2d3 b8d7",
    "g1f3 g8f6 c2c4 g7g6 b1c3 f8g7 e2e4 d7d6 d2d4 e8g8",
    "b2b3 e7e5 c1b2 b8c6 e2e3 g8f6 f1b5 d7d6 g1e2 c8d7",
)
_BOOK = tuple(tuple(chess.Move.from_uci(m) for m in line.split()) for line in OPENING_BOOK)
_VALUE = {chess.PAWN: 1, chess.KNIGHT: 3, chess.BISHOP: 3, chess.ROOK: 5, chess.QUEEN: 9, chess.KING: 0}
MAX_BOOK_PLIES = 6
SAME_PIECE_FACTOR = 0.9
_CENTER_FILES = (2, 3, 4, 5)  # c-f
_QUIET_WEIGHT = {chess.QUEEN: 0.5, chess.ROOK: 0.4, chess.KING: 0.1}


def _move_weights(board: chess.Board, legal: list[chess.Move], moved_to: set[int]) -> list[float]:
    us = board.turn
    them_mask = board.occupied_co[not us]
    enemy_pawn_attacks = 0
    pawn_attacks = chess.BB_PAWN_ATTACKS[not us]
    for sq in chess.scan_forward(board.pieces_mask(chess.PAWN, not us)):
        enemy_pawn_attacks |= pawn_attacks[sq]
    back_rank = 0 if us == chess.WHITE else 7
    piece_type_at = board.piece_type_at
    weights = []
    append = weights.append
    for move in legal:
        src, dst = move.from_square, move.to_square
        piece = piece_type_at(src)
        if piece == chess.KING and abs(src - dst) == 2:
            append(9.0)  # castling
            continue
        if them_mask >> dst & 1:
            weight = 3.0 + 2.5 * _VALUE[piece_type_at(dst)] - 0.3 * _VALUE[piece]
        elif piece == chess.PAWN:
            if (src ^ dst) & 7:  # en passant
                weight = 5.2
            else:
                weight = 3.5 if (src & 7) in _CENTER_FILES else 0.8
        elif piece == chess.KNIGHT or piece == chess.BISHOP:
            weight = 3.5 if (src >> 3) == back_rank else 1.0
        else:
            weight = _QUIET_WEIGHT[piece]
        if move.promotion:
            weight += 20.0 if move.promotion == chess.QUEEN else 0.5
        if src in moved_to:
            weight *= SAME_PIECE_FACTOR
        if (dst >> 3) == back_rank and piece != chess.ROOK:
            weight *= 0.3
        if piece != chess.PAWN and enemy_pawn_attacks >> dst & 1:
            weight *= 0.25
        append(weight)
    return weights


# Positions a few plies from the start recur across games (the book, then popular replies), so their
# FEN and weighted legal moves are memoised by the move path that reaches them; a pure cache that
# never changes a game. Bounded so that a long run's memory stays small.
MEMO_PLIES = 6
CHOICE_MEMO_PLIES = 4  # legal-move lists are bigger than FENs: memoised for fewer plies
MEMO_LIMIT = 100_000
_fen_memo: dict[str, str] = {}
_choice_memo: dict[str, tuple[list[chess.Move], list[float]]] = {}


def _memo_fen(board: chess.Board, path: str | None) -> str:
    if path is None:
        return board.fen()
    fen = _fen_memo.get(path)
    if fen is None:
        fen = board.fen()
        if len(_fen_memo) < MEMO_LIMIT:
            _fen_memo[path] = fen
    return fen


def _play(rng: random.Random, num_plies: int, board: chess.Board, start: int | None) -> list[str] | None:
    """Play `num_plies` moves on the standard-position `board`; the FENs of the positions at plies
    `start` to `num_plies` (none when `start` is None), or None if the game ended sooner.

    Moves are chosen from the legal moves in python-chess's order, so a seed always gives the same game.
    """
    line = rng.choice(_BOOK)
    book_plies = rng.randint(0, min(len(line), MAX_BOOK_PLIES))
    fens: list[str] = []
    moved_to: set[int] = set()
    path: str | None = ""  # the UCI moves so far, while the position is shallow enough to memoise
    for ply in range(num_plies):
        if start is not None and ply >= start:
            fens.append(_memo_fen(board, path))
        if ply < book_plies:
            move = line[ply]
        else:
            memo = path is not None and ply <= CHOICE_MEMO_PLIES
            choice = _choice_memo.get(path) if memo else None
            if choice is None:
                legal = list(board.generate_legal_moves())
                if not legal:
                    return None
                choice = (legal, _move_weights(board, legal, moved_to))
                if memo and len(_choice_memo) < MEMO_LIMIT:
                    _choice_memo[path] = choice
            move = rng.choices(*choice)[0]
        moved_to.discard(move.from_square)
        moved_to.add(move.to_square)
        board.push(move)
        path = f"{path}{move.uci()} " if path is not None and ply < MEMO_PLIES else None
    if start is not None:
        fens.append(_memo_fen(board, path))
    return fens


def play_plausible_game(rng: random.Random, num_plies: int) -> list[chess.Move] | None:
    """`num_plies` legal moves from the standard position, or None if the game ended sooner."""
    board = chess.Board()
    if _play(rng, num_plies, board, None) is None:
        return None
    return list(board.move_stack)


def play_plausible_trajectory(rng: random.Random, start: int, num_actions: int) -> tuple[str, list[str], list[str]] | None:
    """(initial FEN, UCI actions, states) of plies [start, start + num_actions) of one game, or None if it ended sooner.

    Draws from `rng` exactly as `play_plausible_game(rng, start + num_actions)` does (the same game).
    """
    board = chess.Board()
    states = _play(rng, start + num_actions, board, start)
    if states is None:
        return None
    return states[0], [move.uci() for move in board.move_stack[start:]], states
