"""Property tests: the rewards never raise, stay in [0, 1], and read answers the same way wherever they sit."""

import random
import re

import chess
from hypothesis import HealthCheck, given, settings, strategies as st

from rewards import REWARDS
from rewards.parsing import parse_chess_answer, parse_shell_answer
from rewards.scoring import score_example

MANY = settings(max_examples=10_000, deadline=None, database=None, suppress_health_check=list(HealthCheck))
SOME = settings(max_examples=1_000, deadline=None, database=None, suppress_health_check=list(HealthCheck))


def game_fens(n: int, seed: int = 1) -> list[str]:
    rng = random.Random(seed)
    board, fens = chess.Board(), []
    while len(fens) < n:
        moves = list(board.legal_moves)
        if not moves or board.ply() > 80:
            board = chess.Board()
            continue
        board.push(rng.choice(moves))
        fens.append(board.fen())
    return fens


FENS = game_fens(200)
WRAPS = ["{}", "**{}**", "`{}`", "[{}]", "({}).", "\"{}\"", "\\boxed{{{}}}"]
MARKERS = ["FINAL ANSWER:", "final answer:", "**FINAL ANSWER:**", "Final Answer -", "FINAL ANSWER"]

short_text = st.text(max_size=30)
fen_like = st.one_of(
    st.sampled_from(FENS),
    st.builds(lambda f, i, j: f[:i] + f[j:], st.sampled_from(FENS), st.integers(0, 60), st.integers(0, 60)),
    st.builds(" ".join, st.lists(st.sampled_from(["8/8/8/8/8/8/8/8", "w", "b", "-", "KQkq", "0", "1", "e3",
                                                  "rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR", "x/y"]),
                                 max_size=8)),
)
answer_like = st.builds(lambda m, w, a, t: f"{m} {w.format(a)}{t}", st.sampled_from(MARKERS), st.sampled_from(WRAPS),
                        st.one_of(fen_like, st.sampled_from(["1", "2", "3", "0", "4", "1 or 2", "2.5", "#2",
                                                             "shell 3", "choice 1", "12", "-1"])),
                        st.sampled_from(["", ".", "\n", " or 2", "\r\n"]))
completion_text = st.one_of(
    short_text,
    answer_like,
    st.builds(lambda a, b: a + "\n" + b, short_text, answer_like),
    st.builds(lambda a, b: a + b, answer_like, short_text),
)
completion = st.one_of(
    completion_text, st.none(), st.integers(), st.binary(max_size=20),
    st.builds(lambda t: [{"role": "assistant", "content": t}], completion_text),
    st.builds(lambda t: [{"role": "assistant", "content": [{"type": "text", "text": t}]}], completion_text),
    st.sampled_from([[], [{}], [{"role": "assistant"}], [{"content": None}], [{"content": [{"type": "image"}]}],
                     [{"role": "assistant", "content": [None, 3, {"text": 5}]}], {"content": {"text": "2"}},
                     [[["FINAL ANSWER: 2"]]], 2.5, float("nan"), object()]),
)
chess_target = st.one_of(st.sampled_from(FENS), fen_like, st.none(), st.integers(), short_text)
shell_target = st.one_of(st.integers(-2, 5), st.sampled_from(["1", "2", "3", " 2 ", "x"]), st.none(), short_text)


def in_unit_interval(values, n):
    return len(values) == n and all(isinstance(v, float) and 0.0 <= v <= 1.0 for v in values)


@MANY
@given(completion, st.one_of(chess_target, shell_target))
def test_rewards_never_raise_and_stay_in_unit_interval(c, target):
    # One generated input feeds every reward, so each reward sees all 10,000 of them.
    for name in ("chess_per_square", "shell_binary", "format"):
        assert in_unit_interval(REWARDS[name]([c], final_state=[target], initial_state=[target]), 1)


@SOME
@given(completion, chess_target, chess_target)
def test_chess_scores_stay_fractions(c, target, initial):
    result = score_example("chess", c, target, initial)
    assert all(0.0 <= result[k] <= 1.0 for k in ("accuracy", "exact_match", "exact_board_match", "legal_board"))
    assert 0 <= result["changed_correct"] <= result["changed_total"] <= 64
    assert REWARDS["chess_per_square"]([c], final_state=[target]) == [result["accuracy"]]


@SOME
@given(st.text(max_size=200), st.sampled_from(FENS), st.sampled_from(WRAPS), st.sampled_from(MARKERS))
def test_correct_chess_answer_after_any_reasoning_scores_1(reasoning, target, wrap, marker):
    completion = f"{reasoning}\n{marker} {wrap.format(target)}"
    assert REWARDS["chess_per_square"]([completion], final_state=[target]) == [1.0]
    assert REWARDS["format"]([completion], final_state=[target]) == [1.0]


@SOME
@given(st.text(max_size=200), st.sampled_from(FENS), st.text(max_size=60))
def test_lines_below_without_a_final_answer_change_nothing(reasoning, target, after):
    after = "".join(after.split()).lower().replace("finalanswer", "")  # one line, no marker
    completion = f"{reasoning}\nFINAL ANSWER: {target}\n{after}"
    assert parse_chess_answer(completion) == target


@SOME
@given(st.text(max_size=200), st.integers(1, 3), st.sampled_from(["{}", "**{}**", "[{}]", "\\boxed{{{}}}", "shell {}",
                                                                 "choice {}", "Shell #{}", "candidate {}", "{}.", "{}!"]))
def test_correct_shell_answer_after_any_reasoning_scores_1(reasoning, target, form):
    completion = f"{reasoning}\nFINAL ANSWER: {form.format(target)}"
    assert REWARDS["shell_binary"]([completion], final_state=[target]) == [1.0]
    assert REWARDS["shell_binary"]([completion], final_state=[str(target)]) == [1.0]
    assert parse_shell_answer(completion + f" or {target % 3 + 1}") is None


# Straightforward readings written from the protocol's text, sharing no code with rewards.parsing.
def naive_chess_answer(text):
    for line in reversed(text.splitlines()):
        if "final answer" not in line.lower():
            continue
        line = line.replace("\\boxed{", " ").replace("\\boxed", " ")
        for char in "`*[](){}'\",;:.":
            line = line.replace(char, " ")
        tokens = line.split()
        fens = []
        for i in range(len(tokens) - 5):
            try:
                chess.Board(" ".join(tokens[i:i + 6]))
            except ValueError:
                continue
            fens.append(" ".join(tokens[i:i + 6]))
        if len(fens) == 1:
            return fens[0]
    return None


def naive_shell_answer(text):
    text = text.strip()
    if not text:
        return None
    matches = list(re.finditer(r"final\s+answer\s*:\s*", text, re.IGNORECASE))
    if matches:
        rest = text[matches[-1].end():].strip().splitlines()
        text = rest[0] if rest else ""
    text = text.replace("\\boxed", "")
    for char in "`*{}[]":
        text = text.replace(char, "")
    match = re.fullmatch(r"(?:(?:choice|candidate|shell)\s*#?\s*)?([1-3])[.!]?", text.strip(), re.IGNORECASE)
    return int(match.group(1)) if match else None


@SOME
@given(st.lists(st.one_of(answer_like, short_text, fen_like), max_size=5), st.sampled_from(["\n", "\r\n", "\u2028", " "]))
def test_chess_parser_agrees_with_a_board_per_window_reading(pieces, sep):
    text = sep.join(pieces)
    assert parse_chess_answer(text) == naive_chess_answer(text)


shell_piece = st.one_of(
    short_text,
    st.sampled_from(["FINAL ANSWER:", "final answer :", "Final\nAnswer:\n", "**FINAL ANSWER**:", "FINAL ANSWER",
                     "shell", "Shell #", "choice", "candidate", "#", "2", "3.", "1!", "[2]", "**3**", "\\boxed{1}",
                     "(2)", "'2'", " ", "\t", "\n", "\r", "\u2028", "\u00a0", "\u017fhell", "\u0131", "`", "{", "}"]),
)


@settings(max_examples=2_000, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(st.lists(shell_piece, max_size=8))
def test_shell_parser_agrees_with_the_protocols_regexes(pieces):
    text = "".join(pieces)
    assert parse_shell_answer(text) == naive_shell_answer(text)


@SOME
@given(completion, st.one_of(st.sampled_from(FENS), st.integers(1, 3)))
def test_format_reward_is_one_exactly_where_the_parser_reads_a_marked_answer(c, target):
    value = REWARDS["format"]([c], final_state=[target])[0]
    if isinstance(target, str):
        assert value == float(parse_chess_answer(c) is not None)
    else:
        assert value == float(parse_shell_answer(c, require_marker=True) is not None)
        assert value == 0.0 or parse_shell_answer(c) is not None
