"""The reward registry and TRL-signature reward functions."""

import subprocess
import sys

import chess
import pytest

import rewards
from rewards import REWARDS, get_reward

START = chess.STARTING_FEN
AFTER_E4 = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1"


def conversational(text):
    return [{"role": "assistant", "content": text}]


def test_registry_names():
    assert set(REWARDS) == {"chess_per_square", "shell_binary", "format"}
    assert get_reward("format") is REWARDS["format"] and REWARDS["format"].__name__ == "format"
    with pytest.raises(ValueError, match="unknown reward 'nope'"):
        get_reward("nope")


def test_chess_per_square_as_trl_calls_it():
    completions = [f"Thinking...\nFINAL ANSWER: {AFTER_E4}", f"FINAL ANSWER: {START}",
                   conversational(f"FINAL ANSWER: {AFTER_E4}"), "FINAL ANSWER: no idea",
                   conversational([{"type": "text", "text": f"FINAL ANSWER: {START}"}])]
    n = len(completions)
    rewards_ = REWARDS["chess_per_square"](prompts=["p"] * n, completions=completions, completion_ids=[[1]] * n,
                                           final_state=[AFTER_E4] * n, initial_state=[START] * n,
                                           example_id=list("abcde"), trainer_state=None)
    assert rewards_ == [1.0, 62 / 64, 1.0, 0.0, 62 / 64]


def test_shell_binary():
    completions = ["FINAL ANSWER: 2", "FINAL ANSWER: 3", "1 or 2", conversational("FINAL ANSWER: 1"), "2"]
    assert REWARDS["shell_binary"](completions, final_state=[2, "2", 2, 1, 2]) == [1.0, 0.0, 0.0, 1.0, 1.0]


HEDGES = ["I considered shell 2 but cannot determine the answer.", "FINAL ANSWER: The ball is under shell 2.",
          "2 (the ball moved twice)", "(2)", "**FINAL ANSWER**: 2", "FINAL ANSWER 2", "final answer is 2", "position 2",
          "FINAL ANSWER: 1 or 2", "FINAL ANSWER: 2 \u2705", "FINAL ANSWER: #2", "The answer: shell 2"]


def test_sentences_that_mention_a_number_earn_no_shell_reward():
    n = len(HEDGES)
    assert REWARDS["shell_binary"](HEDGES, final_state=[2] * n) == [0.0] * n
    assert REWARDS["format"](HEDGES, final_state=[2] * n) == [0.0] * n
    assert REWARDS["shell_binary"](["FINAL ANSWER:\n2", "FINAL ANSWER: **shell #2**."], final_state=[2, 2]) == [1.0, 1.0]
    assert REWARDS["format"](["FINAL ANSWER:\n2", "FINAL ANSWER: **shell #2**."], final_state=[2, 2]) == [1.0, 1.0]


def test_chess_reward_follows_the_evaluator_on_punctuation_and_long_tails():
    completions = [f"FINAL ANSWER:{AFTER_E4}", f"FINAL ANSWER: {AFTER_E4}!", f"FINAL ANSWER: ${AFTER_E4}$",
                   "FINAL ANSWER: " + ",".join(AFTER_E4.split()), f"FINAL ANSWER: {AFTER_E4}\n" + "tail " * 5000]
    assert REWARDS["chess_per_square"](completions, final_state=[AFTER_E4] * 5) == [1.0, 0.0, 0.0, 1.0, 1.0]
    assert REWARDS["format"](completions, final_state=[AFTER_E4] * 5) == [1.0, 0.0, 0.0, 1.0, 1.0]


def test_targets_are_read_like_the_evaluator():
    assert REWARDS["chess_per_square"]([f"FINAL ANSWER: {AFTER_E4}"], final_state=[f"`{AFTER_E4}`\n"]) == [1.0]
    assert REWARDS["shell_binary"](["FINAL ANSWER: 2"] * 3, final_state=["**2**", " 2\n", "02"]) == [1.0, 1.0, 0.0]


def test_format_reward_reads_the_domain_from_final_state():
    fmt = REWARDS["format"]
    assert fmt([f"FINAL ANSWER: {START}", "FINAL ANSWER: 2", "2", "FINAL ANSWER: 9"],
               final_state=[AFTER_E4, 1, 1, 1]) == [1.0, 1.0, 0.0, 0.0]
    # A shell answer is not a well-formed chess answer and the other way round.
    assert fmt(["FINAL ANSWER: 2", f"FINAL ANSWER: {START}"], final_state=[AFTER_E4, 3]) == [0.0, 0.0]
    # No usable final_state: either domain's answer counts.
    assert fmt(["FINAL ANSWER: 2", f"FINAL ANSWER: {START}", "hmm"]) == [1.0, 1.0, 0.0]


@pytest.mark.parametrize("name", sorted(REWARDS))
@pytest.mark.parametrize("completions,kwargs", [
    ([], {"final_state": []}),
    ([None, 3, {"x": 1}, [None], b"\xff\xfe"], {"final_state": [None, "x", 5, [], {}]}),
    (["FINAL ANSWER: 2"] * 3, {"final_state": [2]}),               # short column
    (["FINAL ANSWER: 2"] * 2, {"final_state": 2}),                 # scalar column
    (["FINAL ANSWER: 2"], {}),                                    # no column at all
    (["\udcff\u0000FINAL ANSWER: \u212a7/8/8/8/8/8/8/8 w - - 0 1"], {"final_state": ["\u212a7/8/8/8/8/8/8/8 w - - 0 1"]}),
    ([("x" * (1 << 20)) + "FINAL ANSWER: 2"], {"final_state": [2]}),
])
def test_rewards_never_raise(name, completions, kwargs):
    values = REWARDS[name](completions, **kwargs)
    assert len(values) == len(completions)
    assert all(isinstance(v, float) and 0.0 <= v <= 1.0 for v in values)


def test_kelvin_king_counts_as_a_king():
    fen = "\u212a7/8/8/8/8/8/8/8 w - - 0 1"
    assert REWARDS["chess_per_square"]([f"FINAL ANSWER: {fen}"], final_state=["K7/8/8/8/8/8/8/8 w - - 0 1"]) == [1.0]


def test_echoed_prompt_scores_zero():
    prompt = ("What is the final position of the ball? Think step by step then output the final ball "
              "location as FINAL ANSWER: [1, 2, or 3].")
    assert REWARDS["shell_binary"]([prompt], final_state=[1]) == [0.0]
    chess_prompt = "output the final FEN as FINAL ANSWER: [FEN HERE]."
    assert REWARDS["chess_per_square"]([chess_prompt], final_state=[START]) == [0.0]


def test_importing_rewards_loads_no_heavy_library():
    code = ("import sys, rewards, rewards.scoring, rewards.baselines, rewards.parsing; "
            "heavy = [m for m in ('torch', 'transformers', 'datasets', 'trl', 'numpy') if m in sys.modules]; "
            "print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    assert rewards.__all__ == ["REWARDS", "get_reward"]


@pytest.mark.parametrize("name", sorted(REWARDS))
def test_odd_batches_give_one_value_per_completion(name):
    reward = REWARDS[name]
    assert reward(None) == [] and reward(None, final_state=None) == []
    # without a target nothing is right; the format reward needs none
    assert reward(["FINAL ANSWER: 2", None], final_state=None) == ([1.0, 0.0] if name == "format" else [0.0, 0.0])
    # columns of any iterable kind, longer ones read only as far as the batch goes
    assert len(reward(["FINAL ANSWER: 2"] * 2, final_state=(s for s in [2, 2, 2]))) == 2
    assert len(reward(["FINAL ANSWER: 2"] * 3, final_state=range(10 ** 12))) == 3
    odd = [[{"role": "assistant", "content": [[{"type": "text", "text": "FINAL ANSWER: 2"}]]}],
           ({"role": "assistant", "content": ({"type": "text", "text": "FINAL ANSWER: 2"},)},),
           [{"role": "assistant", "content": 2}], [{"role": None, "content": "FINAL ANSWER: 2"}],
           [{"role": "assistant", "content": {"type": "text", "text": None}}], [None, "FINAL ANSWER: 2"], [1.5]]
    values = reward(odd, final_state=[2] * len(odd), initial_state=None)
    assert len(values) == len(odd) and all(isinstance(v, float) and 0.0 <= v <= 1.0 for v in values)


def test_shell_reads_conversational_parts_and_skips_other_roles():
    odd = [[{"role": "assistant", "content": [[{"type": "text", "text": "FINAL ANSWER: 2"}]]}],
           ({"role": "assistant", "content": ({"type": "text", "text": "FINAL ANSWER: 2"},)},),
           [{"role": None, "content": "FINAL ANSWER: 2"}], [None, "FINAL ANSWER: 2"]]
    assert REWARDS["shell_binary"](odd, final_state=[2] * 4) == [1.0, 1.0, 0.0, 1.0]
