"""The string-level FEN checks agree with python-chess itself."""

import random

import chess
from hypothesis import HealthCheck, given, settings, strategies as st

from rewards.fen import accepts_fen, fen_squares, is_legal_position, matching_squares, placement_squares


def board_accepts(fen: str) -> bool:
    try:
        chess.Board(fen)
    except ValueError:
        return False
    return True


def squares_by_python_chess(fen: str) -> str:
    board = chess.Board(fen)
    return "".join(p.symbol() if (p := board.piece_at(sq)) else "." for sq in [chess.square_mirror(s) for s in chess.SQUARES])


def random_positions(n: int, seed: int = 0) -> list[str]:
    rng = random.Random(seed)
    fens = []
    while len(fens) < n:
        board = chess.Board()
        for _ in range(rng.randrange(1, 60)):
            moves = list(board.legal_moves)
            if not moves:
                break
            board.push(rng.choice(moves))
            fens.append(board.fen())
    return fens[:n]


POSITIONS = random_positions(300)
ROW_PIECES = "12345678pnbrqkPNBRQK~/0 9xK\u212a"  # \u212a, the Kelvin sign, is a king to python-chess
FIELD = st.sampled_from(["w", "b", "-", "KQkq", "Kq", "A", "Hh", "KQkqK", "e3", "e9", "h6", "0", "1",
                         "+1", "-1", "1_0", "00", "x", "\u0663", "-0"])
PLACEMENT = st.text(alphabet=ROW_PIECES, max_size=40)
MUTATED = st.builds(lambda fen, i, c: fen[:i] + c + fen[i + 1:], st.sampled_from(POSITIONS),
                    st.integers(0, 70), st.sampled_from(ROW_PIECES))
FEN_LIKE = st.one_of(
    st.builds(lambda p, f: " ".join([p, *f]), PLACEMENT, st.lists(FIELD, max_size=6)),
    st.builds(lambda p, f: " ".join([p.split()[0], *f]), st.sampled_from(POSITIONS), st.lists(FIELD, max_size=6)),
    MUTATED,
)


@settings(max_examples=2000, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(FEN_LIKE)
def test_accepts_fen_matches_python_chess(fen):
    accepts_fen.cache_clear()
    accepted = board_accepts(fen)
    assert accepts_fen(fen) == accepted
    squares = fen_squares(fen)
    if accepted:
        assert squares == squares_by_python_chess(fen)
    else:
        assert squares is None


def test_real_positions_read_like_python_chess():
    for fen in POSITIONS:
        assert accepts_fen(fen)
        assert fen_squares(fen) == squares_by_python_chess(fen)
        assert is_legal_position(fen)


def test_promoted_marker_and_kelvin_sign():
    assert placement_squares("Q~7/8/8/8/8/8/8/8") == "Q" + "." * 63
    assert placement_squares("~Q7/8/8/8/8/8/8/8") is None
    kelvin = "\u212a7/8/8/8/8/8/8/8"
    assert board_accepts(kelvin + " w - - 0 1")
    assert placement_squares(kelvin) == "K" + "." * 63


def test_matching_squares_counts_equal_squares():
    start = fen_squares(chess.STARTING_FEN)
    after = fen_squares("rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1")
    assert matching_squares(start, start) == 64
    assert matching_squares(start, after) == 62
    assert matching_squares("." * 64, start) == 32


def test_legal_position_is_python_chess_is_valid():
    assert not is_legal_position("8/8/8/8/8/8/8/8 w - - 0 1")          # no kings
    assert not is_legal_position("k7/8/8/8/8/8/8/K6P w - - 0 1")       # pawn on the back rank
    assert not is_legal_position("not a fen")
    assert is_legal_position("k7/8/8/8/8/8/8/K7 w - - 0 1")
