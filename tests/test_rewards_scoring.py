"""MET-Bench scores per example, their aggregation with 95% intervals, and the baselines."""

import math
import random
import statistics

import chess
import pytest
from scipy import stats

from rewards.baselines import game_start_baseline, game_start_scores, random_baseline
from rewards.confidence import Z_95, clustered_metric, clustered_ratio, wilson_half_width, wilson_interval
from rewards.scoring import aggregate, read_state, score_example, shell_target

START = chess.STARTING_FEN
AFTER_E4 = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1"
METRIC_SUFFIXES = ("", "_ci_lower", "_ci_upper", "_pm", "_successes", "_total")
CHESS_KEYS = {"count", "invalid_count"} | {
    f"{name}{suffix}" for name in ("accuracy", "exact_match", "exact_board_match", "changed_square_accuracy",
                                   "legal_board_rate") for suffix in METRIC_SUFFIXES}
SHELL_KEYS = {"count", "invalid_count"} | {f"accuracy{suffix}" for suffix in METRIC_SUFFIXES}


def test_game_start_after_e4_scores_62_of_64():
    result = score_example("chess", f"FINAL ANSWER: {START}", AFTER_E4, START)
    assert result["accuracy"] == 62 / 64
    assert result["exact_match"] == 0.0 and result["exact_board_match"] == 0.0
    assert (result["changed_correct"], result["changed_total"]) == (0, 2)
    assert result["legal_board"] == 1.0 and result["valid"]
    assert result["prediction"] == START


def test_correct_answer_after_reasoning_scores_1():
    response = f"1. e2e4: the pawn on e2 moves to e4.\nSo the board is {START} no wait.\nFINAL ANSWER: {AFTER_E4}"
    result = score_example("chess", response, AFTER_E4, START)
    assert result["accuracy"] == 1.0 and result["exact_match"] == 1.0 and result["exact_board_match"] == 1.0
    assert (result["changed_correct"], result["changed_total"]) == (2, 2)


def test_exact_board_without_exact_fen():
    response = "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR w KQkq - 0 1"  # wrong side to move
    result = score_example("chess", response, AFTER_E4, START)
    assert result["exact_board_match"] == 1.0 and result["exact_match"] == 0.0 and result["accuracy"] == 1.0


@pytest.mark.parametrize("predicted,target", [
    # the standard en-passant square, which python-chess drops when no capture is legal
    ("rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq e3 0 1", AFTER_E4),
    (AFTER_E4, "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq e3 0 1"),
    # castling rights the position no longer allows (no rook on h1 / a8), and clocks written 00
    ("4k3/8/8/8/8/8/8/4K3 w KQkq - 0 1", "4k3/8/8/8/8/8/8/4K3 w - - 0 1"),
    ("4k3/8/8/8/8/8/8/4K3 w - - 00 1", "4k3/8/8/8/8/8/8/4K3 w - - 0 1"),
    ("4k3/8/8/8/8/8/8/4K3 w - - 0 0", "4k3/8/8/8/8/8/8/4K3 w - - 0 1"),       # fullmove 0 reads as 1
])
def test_exact_fen_compares_python_chess_normalised_fens(predicted, target):
    result = score_example("chess", f"FINAL ANSWER: {predicted}", target, START)
    assert result["exact_match"] == 1.0 and result["exact_board_match"] == 1.0


@pytest.mark.parametrize("predicted", [
    "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQk - 0 1",     # a castling right still possible, dropped
    "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 1 1",    # another half-move clock
    "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 2",    # another move number
])
def test_exact_fen_still_tells_real_differences_apart(predicted):
    result = score_example("chess", f"FINAL ANSWER: {predicted}", AFTER_E4, START)
    assert result["exact_match"] == 0.0 and result["exact_board_match"] == 1.0


def test_a_legal_en_passant_square_is_kept():
    # after e2e4 d7d5 e4e5 f7f5 white can take en passant on f6: the square is part of the position
    with_ep = "rnbqkbnr/ppp1p1pp/8/3pPp2/8/8/PPPP1PPP/RNBQKBNR w KQkq f6 0 3"
    without = "rnbqkbnr/ppp1p1pp/8/3pPp2/8/8/PPPP1PPP/RNBQKBNR w KQkq - 0 3"
    assert score_example("chess", f"FINAL ANSWER: {without}", with_ep, START)["exact_match"] == 0.0
    assert score_example("chess", f"FINAL ANSWER: {with_ep}", with_ep, START)["exact_match"] == 1.0


@pytest.mark.parametrize("target", [f"`{AFTER_E4}`", f"**{AFTER_E4}**", f"  {AFTER_E4}  ", f"{AFTER_E4}\nsecond line",
                                    f"{AFTER_E4}\r\n", f"*`{AFTER_E4}`*"])
def test_targets_and_initial_states_are_read_like_the_evaluator(target):
    result = score_example("chess", f"FINAL ANSWER: {AFTER_E4}", target, f"`{START}`\n")
    assert result["accuracy"] == 1.0 and result["exact_match"] == 1.0
    assert (result["changed_correct"], result["changed_total"]) == (2, 2)


@pytest.mark.parametrize("target", [f"\n{AFTER_E4}", f"[{AFTER_E4}]", f"FEN: {AFTER_E4}", f"'{AFTER_E4}'"])
def test_targets_read_only_from_their_first_line_without_other_cleaning(target):
    result = score_example("chess", f"FINAL ANSWER: {AFTER_E4}", target, START)
    assert result["valid"] and result["accuracy"] == 0.0 and result["exact_match"] == 0.0


def test_read_state():
    assert read_state(2) == "2" and read_state("`3`\n") == "3" and read_state("**1** ") == "1"
    assert read_state(True) is None and read_state(2.0) is None and read_state(None) is None
    assert read_state("") == "" and read_state("\n2") == ""


def test_invalid_prediction_scores_zero_everywhere():
    result = score_example("chess", "FINAL ANSWER: I could not track it", AFTER_E4, START)
    assert not result["valid"] and result["prediction"] is None
    assert result["accuracy"] == result["exact_match"] == result["exact_board_match"] == result["legal_board"] == 0
    assert (result["changed_correct"], result["changed_total"]) == (0, 2)


def test_illegal_but_parseable_board():
    result = score_example("chess", "FINAL ANSWER: 8/8/8/8/8/8/8/8 w - - 0 1", AFTER_E4, START)
    assert result["valid"] and result["legal_board"] == 0.0 and result["accuracy"] == 32 / 64


@pytest.mark.parametrize("target,initial", [(None, None), ("garbage", START), (42, [1]), ("x" * 10**6, None)])
def test_bad_targets_score_zero_without_raising(target, initial):
    result = score_example("chess", f"FINAL ANSWER: {AFTER_E4}", target, initial)
    assert result["accuracy"] == 0.0 and result["changed_total"] == 0


def test_shell_scores():
    assert score_example("shell", "FINAL ANSWER: 2", 2) == {"valid": True, "accuracy": 1.0, "prediction": 2}
    assert score_example("shell", "FINAL ANSWER: 2", "2")["accuracy"] == 1.0
    assert score_example("shell", "FINAL ANSWER: 3", 2) == {"valid": True, "accuracy": 0.0, "prediction": 3}
    assert score_example("shell", "FINAL ANSWER: 1 or 2", 2) == {"valid": False, "accuracy": 0.0, "prediction": None}


def test_unknown_domain_is_a_value_error():
    with pytest.raises(ValueError, match="unknown domain"):
        score_example("minecraft", "FINAL ANSWER: 1", 1)
    with pytest.raises(ValueError, match="unknown domain"):
        aggregate("checkers", [])


def test_wilson_matches_scipy():
    for k, n in [(0, 3), (8, 10), (250, 500), (500, 500), (1, 1)]:
        expected = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
        assert wilson_interval(k, n) == pytest.approx((expected.low, expected.high), abs=1e-9)
        centre, half = wilson_half_width(k, n)
        assert (centre - half, centre + half) == pytest.approx((expected.low, expected.high), abs=1e-9)
    # no examples: the evaluator's Wilson interval is (0, 0)
    assert wilson_interval(0, 0) == (0.0, 0.0) and wilson_half_width(0, 0) == (0.0, 0.0)


def test_clustered_interval_with_equal_denominators_is_the_mean_and_its_standard_error():
    scores = [0.5, 0.75, 1.0, 0.875, 0.25]
    ratio, half = clustered_ratio(scores, [1.0] * len(scores))
    assert ratio == pytest.approx(statistics.mean(scores))
    assert half == pytest.approx(Z_95 * statistics.stdev(scores) / math.sqrt(len(scores)))


def test_clustered_ratio_hand_computed_and_degenerate():
    # clusters (correct, total): residuals -0.5, 0.5, -0.75, 0.75 around the ratio 6/8
    ratio, half = clustered_ratio([1, 2, 0, 3], [2, 2, 1, 3])
    assert ratio == 0.75 and half == pytest.approx(Z_95 * math.sqrt(4 / 3 * 1.625) / 8)
    metric = clustered_metric("m", [1, 2, 0, 3], [2, 2, 1, 3])
    assert metric["m_ci_upper"] == pytest.approx(0.75 + half) and metric["m_ci_upper"] > 1.0  # not clipped
    assert (metric["m_successes"], metric["m_total"]) == (6, 8)
    assert clustered_ratio([5], [0]) == (None, None)        # no cluster: no value
    assert clustered_ratio([1], [2]) == (0.5, None)         # one cluster: no interval
    assert clustered_metric("m", [1], [2]) == {"m": 0.5, "m_ci_lower": None, "m_ci_upper": None, "m_pm": None,
                                               "m_successes": 1, "m_total": 2}


def test_aggregate_chess():
    per_example = [
        score_example("chess", f"FINAL ANSWER: {AFTER_E4}", AFTER_E4, START),
        score_example("chess", f"FINAL ANSWER: {START}", AFTER_E4, START),
        score_example("chess", "no answer", AFTER_E4, START),
        score_example("chess", f"FINAL ANSWER: {START}", START, START),  # no changed square: adds nothing
    ]
    summary = aggregate("chess", per_example)
    assert set(summary) == CHESS_KEYS
    assert summary["count"] == 4 and summary["invalid_count"] == 1
    board_scores = [1, 62 / 64, 0, 1]
    assert summary["accuracy"] == pytest.approx(statistics.mean(board_scores))
    assert summary["accuracy_pm"] == pytest.approx(Z_95 * statistics.stdev(board_scores) / 2)
    assert (summary["accuracy_successes"], summary["accuracy_total"]) == (64 + 62 + 64, 256)
    assert summary["exact_match"] == 0.5 and summary["exact_board_match"] == 0.5
    assert (summary["exact_match_successes"], summary["exact_match_total"]) == (2, 4)
    assert summary["legal_board_rate"] == 0.75 and summary["legal_board_rate_successes"] == 3
    assert summary["changed_square_accuracy"] == pytest.approx(2 / 6)
    assert (summary["changed_square_accuracy_successes"], summary["changed_square_accuracy_total"]) == (2, 6)
    for name in ("accuracy", "exact_match", "exact_board_match", "changed_square_accuracy", "legal_board_rate"):
        assert summary[f"{name}_ci_lower"] <= summary[name] <= summary[f"{name}_ci_upper"]
        if name in ("accuracy", "changed_square_accuracy"):  # clustered: value plus or minus the half-width
            assert summary[f"{name}_ci_upper"] - summary[name] == pytest.approx(summary[f"{name}_pm"])
    expected = stats.binomtest(2, 4).proportion_ci(method="wilson")
    assert (summary["exact_match_ci_lower"], summary["exact_match_ci_upper"]) == pytest.approx(
        (expected.low, expected.high))
    assert summary["exact_match_pm"] == pytest.approx((expected.high - expected.low) / 2)


def test_aggregate_shell():
    per_example = [score_example("shell", r, 2) for r in ("FINAL ANSWER: 2", "FINAL ANSWER: 3", "1 or 2", "2")]
    summary = aggregate("shell", per_example)
    assert set(summary) == SHELL_KEYS
    assert summary["accuracy"] == 0.5 and summary["invalid_count"] == 1 and summary["count"] == 4
    assert (summary["accuracy_successes"], summary["accuracy_total"]) == (2, 4)
    expected = stats.binomtest(2, 4).proportion_ci(method="wilson")
    assert summary["accuracy_pm"] == pytest.approx((expected.high - expected.low) / 2)


def test_degenerate_cases_as_the_evaluator_reports_them():
    # no examples: rates are 0 with the Wilson interval (0, 0); clustered metrics have no value
    for domain, keys in (("chess", CHESS_KEYS), ("shell", SHELL_KEYS)):
        empty = aggregate(domain, [])
        assert set(empty) == keys and empty["count"] == 0
    empty = aggregate("chess", [])
    assert (empty["exact_match"], empty["exact_match_ci_lower"], empty["exact_match_ci_upper"]) == (0.0, 0.0, 0.0)
    assert empty["exact_match_pm"] == 0.0
    assert empty["accuracy"] is None and empty["accuracy_pm"] is None and empty["accuracy_ci_lower"] is None
    shell = aggregate("shell", [])
    assert (shell["accuracy"], shell["accuracy_ci_lower"], shell["accuracy_ci_upper"], shell["accuracy_pm"]) == (
        0.0, 0.0, 0.0, 0.0)
    # one example: a clustered metric has its value but no interval; rates keep their Wilson interval
    one = aggregate("chess", [score_example("chess", f"FINAL ANSWER: {START}", AFTER_E4, START)])
    assert one["accuracy"] == 62 / 64 and one["accuracy_ci_lower"] is None and one["accuracy_pm"] is None
    assert one["changed_square_accuracy"] == 0.0 and one["changed_square_accuracy_pm"] is None
    assert one["exact_match_ci_upper"] > 0.0 and one["exact_match_pm"] > 0.0
    # no changed square in any example: no changed-square metric at all
    still = aggregate("chess", [score_example("chess", f"FINAL ANSWER: {START}", START, START)] * 3)
    assert still["changed_square_accuracy"] is None and still["changed_square_accuracy_ci_lower"] is None
    assert still["accuracy"] == 1.0 and still["accuracy_pm"] == 0.0


def test_shell_targets():
    assert [shell_target(t) for t in (2, "2", " 3 ", "`1`", "**2**", "2\nmore")] == [2, 2, 3, 1, 2, 2]
    assert [shell_target(t) for t in (True, 2.0, "02", "+2", "2.0", "", None, "\u0662", [2])] == [None] * 9
    assert score_example("shell", "FINAL ANSWER: 2", "02")["accuracy"] == 0.0


def random_rows(n: int, plies: int, seed: int = 0) -> list[dict]:
    rng = random.Random(seed)
    rows = []
    for _ in range(n):
        board = chess.Board()
        for _ in range(plies):
            board.push(rng.choice(list(board.legal_moves)))
        rows.append({"initial_state": START, "final_state": board.fen()})
    return rows


def test_game_start_baseline_is_computed_by_the_scorer():
    assert game_start_baseline([{"initial_state": START, "final_state": AFTER_E4}])["accuracy"] == 62 / 64
    rows = random_rows(20, 10)
    summary = game_start_baseline(rows)
    start = chess.Board()
    expected = [sum(start.piece_at(sq) == chess.Board(r["final_state"]).piece_at(sq) for sq in chess.SQUARES) / 64
                for r in rows]
    assert summary["accuracy"] == pytest.approx(statistics.mean(expected))
    assert summary["invalid_count"] == 0 and summary["changed_square_accuracy"] == 0.0
    assert summary["changed_square_accuracy_successes"] == 0 and summary["changed_square_accuracy_total"] > 0
    assert [s["accuracy"] for s in game_start_scores(rows)] == pytest.approx(expected)


def test_random_baseline():
    assert random_baseline() == pytest.approx(1 / 3)
    assert random_baseline("shell", [1, 2, 3, "2", 7]) == pytest.approx(4 / 15)
    assert random_baseline("shell", []) == 0.0
    with pytest.raises(ValueError):
        random_baseline("chess")
