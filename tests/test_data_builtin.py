import random

import chess
import pytest

from data_gen import builtin_games
from data_gen.builtin_games import play_plausible_game, play_plausible_trajectory
from data_gen.chess_games import replay
from data_gen.errors import VerificationError
from data_gen.render import encode_png, encoded_action, render_action
from data_gen.verify import check_generated


@pytest.mark.parametrize("start", [0, 3, 17])
def test_trajectory_is_the_game_replayed_by_python_chess(start):
    for seed in range(30):
        moves = play_plausible_game(random.Random(seed), start + 8)
        item = play_plausible_trajectory(random.Random(seed), start, 8)
        assert (moves is None) == (item is None)
        if moves is None:
            continue
        board = chess.Board()
        for move in moves[:start]:
            board.push(move)
        initial, actions, states = item
        assert initial == board.fen() and actions == [m.uci() for m in moves[start:]]
        assert states == replay(initial, actions)


def test_memoised_positions_give_the_same_games(monkeypatch):
    first = [play_plausible_trajectory(random.Random(seed), 0, 10) for seed in range(40)]
    assert builtin_games._fen_memo and builtin_games._choice_memo  # the memo was used
    monkeypatch.setattr(builtin_games, "_fen_memo", {})
    monkeypatch.setattr(builtin_games, "_choice_memo", {})
    monkeypatch.setattr(builtin_games, "MEMO_LIMIT", 0)  # nothing memoised: every FEN and move list fresh
    assert [play_plausible_trajectory(random.Random(seed), 0, 10) for seed in range(40)] == first


def test_generation_check_rejects_wrong_trajectories():
    initial, actions, states = play_plausible_trajectory(random.Random(1), 0, 6)
    check_generated((initial, actions, states), "chess", "ok")
    swapped = states[:2] + [states[3], states[2]] + states[4:]
    bad_final = states[:-1] + [states[-2]]
    illegal = actions[:-1] + ["a1a8"]
    for item, message in [((initial, actions, swapped), "state 2"), ((initial, actions, bad_final), "state"),
                          ((initial, illegal, states), "illegal"), ((initial, actions, states[:-1]), "6 actions")]:
        with pytest.raises(VerificationError, match=message):
            check_generated(item, "chess", "row-7")
    with pytest.raises(VerificationError, match="swap rule"):
        check_generated((1, ["1 swap 2"], [1, 1]), "shell", "row-8")


@pytest.mark.parametrize("domain, action", [("chess", "e7e8q"), ("chess", "g1f3"), ("shell", "1 swap 3")])
def test_cached_png_bytes_are_the_rendered_image(domain, action):
    assert encoded_action(domain, action, 96) == encode_png(render_action(domain, action, 96))
    assert encoded_action(domain, action, 96) is encoded_action(domain, action, 96)
