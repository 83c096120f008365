"""Worked cases for the MET-Bench answer parsers."""

import chess
import pytest

from rewards.parsing import answer_tokens, parse_chess_answer, parse_shell_answer
from rewards.text import MAX_RESPONSE_CHARS, completion_text

START = chess.STARTING_FEN
AFTER_E4 = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1"


@pytest.mark.parametrize("response", [
    f"FINAL ANSWER: {AFTER_E4}",
    f"final answer: {AFTER_E4}",
    f"**FINAL ANSWER:** `{AFTER_E4}`",
    f"FINAL ANSWER: [{AFTER_E4}].",
    f"Final Answer: ({AFTER_E4})",
    f"FINAL ANSWER: \\boxed{{{AFTER_E4}}}",
    f"FINAL ANSWER: \"{AFTER_E4}\"",
    f"Step 1: e2e4 moves the pawn.\nBoard: {START}\n\nFINAL ANSWER: {AFTER_E4}\n",
    f"FINAL ANSWER: {AFTER_E4}\nThat is my answer.",
    f"  FINAL ANSWER:   {AFTER_E4.replace(' ', '   ')}  ",
])
def test_chess_answer_forms(response):
    assert parse_chess_answer(response) == AFTER_E4


@pytest.mark.parametrize("response", [
    "",
    None,
    AFTER_E4,                                              # no final answer line
    f"FINAL ANSWER:\n{AFTER_E4}",                         # FEN on another line
    f"FINAL ANSWER: {AFTER_E4} or {START}",               # two FENs on the line
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR",  # placement only
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq -",  # four fields
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPPP/RNBQKBNR b KQkq - 0 1",  # 9 columns
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP b KQkq - 0 1",  # 7 ranks
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR x KQkq - 0 1",  # bad turn
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq e9 0 1",  # bad en passant
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - -1 1",  # negative clock
    "FINAL ANSWER: rnbqkbnr/pppppppp/44/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1",  # two digits
    "FINAL ANSWER: [FEN HERE]",
])
def test_chess_invalid_answers(response):
    assert parse_chess_answer(response) is None


def test_chess_reads_lines_from_the_bottom():
    response = f"FINAL ANSWER: {START}\nOn second thought:\nFINAL ANSWER: {AFTER_E4}"
    assert parse_chess_answer(response) == AFTER_E4


def test_chess_skips_a_final_answer_line_without_exactly_one_fen():
    response = f"FINAL ANSWER: {START}\nFINAL ANSWER: {AFTER_E4} or {START}\nFINAL ANSWER: unsure"
    assert parse_chess_answer(response) == START


def test_chess_python_chess_decides_validity():
    # python-chess accepts a position it would not call legal (no kings): the parser follows it.
    fen = "8/8/8/8/8/8/8/8 w - - 0 1"
    assert parse_chess_answer(f"FINAL ANSWER: {fen}") == fen
    assert parse_chess_answer("FINAL ANSWER: 8/8/8/8/8/8/8/8 w - - 0 +1") == "8/8/8/8/8/8/8/8 w - - 0 +1"


def test_chess_line_breaks_other_than_newline():
    assert parse_chess_answer(f"thinking\r\nFINAL ANSWER: {AFTER_E4}\r\n") == AFTER_E4
    assert parse_chess_answer(f"FINAL ANSWER:\u2028{AFTER_E4}") is None
    assert parse_chess_answer(f"é\u2028FINAL ANSWER: {AFTER_E4}") == AFTER_E4


def test_answer_tokens_strip_markdown_and_keep_fen_characters():
    assert answer_tokens("**FINAL ANSWER:** `8/8 w - -.`") == ["FINAL", "ANSWER", "8/8", "w", "-", "-"]
    assert answer_tokens("Q~/8") == ["Q~/8"]


@pytest.mark.parametrize("response,expected", [
    ("FINAL ANSWER: 2", 2),
    ("final answer: 3", 3),
    ("FINAL ANSWER: 1.", 1),
    ("FINAL ANSWER: **2**", 2),
    ("**FINAL ANSWER**: 2", 2),
    ("FINAL ANSWER: [2]", 2),
    ("FINAL ANSWER: \\boxed{3}", 3),
    ("FINAL ANSWER: choice 2", 2),
    ("FINAL ANSWER: Shell 3", 3),
    ("FINAL ANSWER: #1", 1),
    ("FINAL ANSWER: shell #2.", 2),
    ("The ball starts at 1. After 1 swap 2 it is at 2.\nFINAL ANSWER: 2", 2),
    ("FINAL ANSWER: 1\nFINAL ANSWER: 3\nbecause 3 swap 1 happened", 3),
    ("2", 2),
    ("  3\n", 3),
    ("The ball ends under shell 2.", 2),
])
def test_shell_answer_forms(response, expected):
    assert parse_shell_answer(response) == expected


@pytest.mark.parametrize("response", [
    "", None, "FINAL ANSWER: 1 or 2", "FINAL ANSWER: 12", "FINAL ANSWER: 0", "FINAL ANSWER: 4",
    "FINAL ANSWER: 2.5", "FINAL ANSWER: -1", "FINAL ANSWER: 2, 3", "FINAL ANSWER:", "FINAL ANSWER:\n2",
    "FINAL ANSWER: two", "FINAL ANSWER: 02",
    "Start at 1, then 1 swap 2 gives 2",  # no marker: more than one number in the whole response
    "FINAL ANSWER: 2\nFINAL ANSWER: 1 or 3",  # the last marker wins, and it is ambiguous
])
def test_shell_invalid_answers(response):
    assert parse_shell_answer(response) is None


def test_shell_require_marker_and_choices():
    assert parse_shell_answer("2", require_marker=True) is None
    assert parse_shell_answer("FINAL ANSWER: 2", require_marker=True) == 2
    assert parse_shell_answer("FINAL ANSWER: 4", num_choices=4) == 4


def test_conversational_completions_are_read():
    parts = [{"role": "assistant", "content": [{"type": "text", "text": "FINAL ANSWER: "},
                                               {"type": "text", "text": AFTER_E4}]}]
    assert parse_chess_answer(parts) == AFTER_E4
    assert parse_shell_answer([{"role": "assistant", "content": "FINAL ANSWER: 3"}]) == 3
    assert parse_shell_answer([{"role": "user", "content": "FINAL ANSWER: 3"}]) is None
    assert parse_shell_answer({"role": "assistant", "content": "FINAL ANSWER: 1"}) == 1
    assert parse_shell_answer(b"FINAL ANSWER: 2") == 2


def test_huge_inputs_are_cut_to_their_tail():
    filler = "x" * (1 << 20)
    assert len(completion_text(filler)) == MAX_RESPONSE_CHARS
    assert completion_text("a" + "b" * MAX_RESPONSE_CHARS) == "b" * MAX_RESPONSE_CHARS
    # The answer at the end of a megabyte is found; one before the kept tail is never looked at.
    assert parse_chess_answer(filler + f"\nFINAL ANSWER: {AFTER_E4}") == AFTER_E4
    assert parse_chess_answer(f"FINAL ANSWER: {AFTER_E4}\n" + filler) is None
    assert parse_shell_answer(filler + "\nFINAL ANSWER: 2") == 2
    assert parse_shell_answer("FINAL ANSWER: 2\n" + "y" * MAX_RESPONSE_CHARS) is None
    nested = [{"role": "assistant", "content": [{"type": "text", "text": filler + "FINAL ANSWER: 3"}]}]
    assert len(completion_text(nested)) == MAX_RESPONSE_CHARS
    assert parse_shell_answer(nested) == 3
