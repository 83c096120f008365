"""MET-Bench scores per example, their aggregation with 95% intervals, and the baselines."""

import math
import random
import statistics

import chess
import pytest
from scipy import stats

from rewards.baselines import game_start_baseline, game_start_scores, random_baseline
from rewards.confidence import Z_95, clustered_ratio, wilson_interval
from rewards.scoring import aggregate, score_example

START = chess.STARTING_FEN
AFTER_E4 = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1"
CHESS_KEYS = {"count", "invalid_count"} | {
    f"{name}{suffix}" for name in ("accuracy", "exact_match", "exact_board_match", "changed_square_accuracy",
                                   "legal_board_rate") for suffix in ("", "_ci_lower", "_ci_upper")}
SHELL_KEYS = {"count", "invalid_count", "accuracy", "accuracy_ci_lower", "accuracy_ci_upper"}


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
    response = "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq e3 0 1"
    result = score_example("chess", response, AFTER_E4, START)
    assert result["exact_board_match"] == 1.0 and result["exact_match"] == 0.0 and result["accuracy"] == 1.0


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
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_clustered_interval_with_equal_denominators_is_the_mean_and_its_standard_error():
    scores = [0.5, 0.75, 1.0, 0.875, 0.25]
    ratio, lower, upper = clustered_ratio(scores, [1.0] * len(scores))
    half = Z_95 * statistics.stdev(scores) / math.sqrt(len(scores))
    assert ratio == pytest.approx(statistics.mean(scores))
    assert (lower, upper) == pytest.approx((ratio - half, ratio + half))


def test_clustered_ratio_hand_computed():
    # clusters (correct, total): residuals -0.5, 0.5, -0.75, 0.75 around the ratio 6/8
    ratio, lower, upper = clustered_ratio([1, 2, 0, 3], [2, 2, 1, 3])
    se = math.sqrt(4 / 3 * 1.625) / 8
    assert ratio == 0.75
    assert lower == pytest.approx(0.75 - Z_95 * se) and upper == 1.0  # clipped to [0, 1]
    assert clustered_ratio([5], [0]) == (0.0, 0.0, 1.0)
    assert clustered_ratio([1], [2]) == (0.5, 0.0, 1.0)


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
    assert summary["accuracy"] == pytest.approx((1 + 62 / 64 + 0 + 1) / 4)
    assert summary["exact_match"] == 0.5 and summary["exact_board_match"] == 0.5
    assert summary["legal_board_rate"] == 0.75
    assert summary["changed_square_accuracy"] == pytest.approx(2 / 6)
    for name in ("accuracy", "exact_match", "exact_board_match", "changed_square_accuracy", "legal_board_rate"):
        assert 0.0 <= summary[f"{name}_ci_lower"] <= summary[name] <= summary[f"{name}_ci_upper"] <= 1.0
    expected = stats.binomtest(2, 4).proportion_ci(method="wilson")
    assert (summary["exact_match_ci_lower"], summary["exact_match_ci_upper"]) == pytest.approx(
        (expected.low, expected.high))


def test_aggregate_shell_and_empty():
    per_example = [score_example("shell", r, 2) for r in ("FINAL ANSWER: 2", "FINAL ANSWER: 3", "1 or 2", "2")]
    summary = aggregate("shell", per_example)
    assert set(summary) == SHELL_KEYS
    assert summary["accuracy"] == 0.5 and summary["invalid_count"] == 1 and summary["count"] == 4
    empty = aggregate("chess", [])
    assert set(empty) == CHESS_KEYS and empty["count"] == 0 and empty["accuracy"] == 0.0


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
    assert [s["accuracy"] for s in game_start_scores(rows)] == pytest.approx(expected)


def test_random_baseline():
    assert random_baseline() == pytest.approx(1 / 3)
    assert random_baseline("shell", [1, 2, 3, "2", 7]) == pytest.approx(4 / 15)
    assert random_baseline("shell", []) == 0.0
    with pytest.raises(ValueError):
        random_baseline("chess")
