"""The per-square chess reward tells the colours apart: a white pawn where a black one stands is a wrong square."""

import chess
import pytest

from rewards import REWARDS
from rewards.scoring import score_example


def _with_placement(fen: str, placement: str) -> str:
    return " ".join([placement, *fen.split()[1:]])


def _positions():
    board = chess.Board()
    yield board.fen()
    for move in ("e2e4", "e7e5", "g1f3", "b8c6", "f1b5"):
        board.push_uci(move)
    yield board.fen()


@pytest.mark.parametrize("target", list(_positions()))
def test_every_piece_in_the_other_colour_scores_only_the_empty_squares(target):
    placement = target.split()[0]
    swapped = _with_placement(target, placement.swapcase())
    empty = sum(int(c) for c in placement if c.isdigit())
    reward = REWARDS["chess_per_square"]([f"FINAL ANSWER: {swapped}"], final_state=[target])[0]
    assert reward == empty / 64 < 1
    scores = score_example("chess", f"FINAL ANSWER: {swapped}", target, initial_state=target)
    assert scores["accuracy"] == empty / 64 and not scores["exact_match"]


def test_one_piece_of_the_wrong_colour_is_one_wrong_square():
    target = chess.Board().fen()
    board = chess.Board()
    board.set_piece_at(chess.E2, chess.Piece(chess.PAWN, chess.BLACK))  # P -> p on e2, nothing else
    answer = f"FINAL ANSWER: {board.fen()}"
    assert REWARDS["chess_per_square"]([answer], final_state=[target])[0] == 63 / 64
    assert REWARDS["chess_per_square"]([f"FINAL ANSWER: {target}"], final_state=[target])[0] == 1.0
