"""The MET-Bench evaluator's parsing rules, pinned with the protocol's own examples and adversarial cases."""

import chess
import pytest

from rewards.parsing import SPACED_CHARS, answer_tokens, parse_chess_answer, parse_shell_answer
from rewards.text import completion_text

START = chess.STARTING_FEN
AFTER_E4 = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1"
E4_FIELDS = AFTER_E4.split()


# --- chess: which lines are read -------------------------------------------------------------------------

def test_chess_reads_lines_from_the_bottom():
    assert parse_chess_answer(f"FINAL ANSWER: {START}\nOn second thought:\nFINAL ANSWER: {AFTER_E4}") == AFTER_E4


def test_chess_skips_a_final_answer_line_without_exactly_one_fen():
    response = f"FINAL ANSWER: {START}\nFINAL ANSWER: {AFTER_E4} or {START}\nFINAL ANSWER: unsure"
    assert parse_chess_answer(response) == START


@pytest.mark.parametrize("marker", ["final answer", "FINAL ANSWER", "Final Answer", "fInAl AnSwEr", "my final answers"])
def test_chess_marker_in_any_case_anywhere_in_the_line(marker):
    assert parse_chess_answer(f"{marker} {AFTER_E4}") == AFTER_E4
    assert parse_chess_answer(f"{AFTER_E4} is my {marker}") == AFTER_E4


@pytest.mark.parametrize("response", [
    AFTER_E4,                                               # no marker anywhere
    f"FINAL ANSWER:\n{AFTER_E4}",                          # the FEN is on another line than the marker
    f"FINAL  ANSWER: {AFTER_E4}",                          # two spaces: not the marker
    f"FINAL_ANSWER: {AFTER_E4}",
    f"FINALANSWER: {AFTER_E4}",
    f"F\u0131nal answer: {AFTER_E4}",                      # dotless i: str.lower() keeps it
    f"FINAL ANSWER: {AFTER_E4} or {START}",                # two candidates on the line
    f"FINAL ANSWER: {AFTER_E4} {AFTER_E4}",                # the same FEN twice is two candidates too
])
def test_chess_lines_that_give_no_answer(response):
    assert parse_chess_answer(response) is None


def test_chess_line_breaks_are_those_of_splitlines():
    assert parse_chess_answer(f"thinking\r\nFINAL ANSWER: {AFTER_E4}\r\n") == AFTER_E4
    assert parse_chess_answer(f"FINAL ANSWER: {START}\rno FEN here") == START
    for brk in ("\r", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029"):
        assert parse_chess_answer(f"FINAL ANSWER:{brk}{AFTER_E4}") is None, repr(brk)
        assert parse_chess_answer(f"thinking{brk}FINAL ANSWER: {AFTER_E4}") == AFTER_E4, repr(brk)
    assert parse_chess_answer(f"FINAL ANSWER:\u00a0{AFTER_E4}") == AFTER_E4  # no-break space: whitespace


# --- chess: what is removed from the line ------------------------------------------------------------------

@pytest.mark.parametrize("response", [
    f"FINAL ANSWER: {AFTER_E4}",
    f"FINAL ANSWER:{AFTER_E4}",                            # the protocol's examples
    f"FINAL ANSWER FEN:{AFTER_E4}",
    "FINAL ANSWER: " + ",".join(E4_FIELDS),                # comma-separated fields
    f"FINAL ANSWER: [{AFTER_E4}](https://lichess.org/analysis)",
    f"**FINAL ANSWER:** `{AFTER_E4}`",
    f"FINAL ANSWER: [{AFTER_E4}].",
    f"Final Answer: ({AFTER_E4})",
    f"FINAL ANSWER: \\boxed{{{AFTER_E4}}}",
    f"FINAL ANSWER: \\boxed {AFTER_E4}",
    f"FINAL ANSWER:\\boxed{AFTER_E4}",                     # \boxed glued to the FEN
    f"FINAL ANSWER: \"{AFTER_E4}\"",
    f"FINAL ANSWER: \\text{{{AFTER_E4}}}",                 # the braces become spaces, so \text stands apart
    f"FINAL ANSWER: '{AFTER_E4}';",
    f"FINAL ANSWER: {{{AFTER_E4}}}",
    f"FINAL ANSWER: *{AFTER_E4}*",
    "FINAL ANSWER: " + ".".join(E4_FIELDS) + ".",
    "FINAL ANSWER: " + ";".join(E4_FIELDS),
    f"Step 1: e2e4 moves the pawn.\nBoard: {START}\n\nFINAL ANSWER: {AFTER_E4}\n",
    f"FINAL ANSWER: {AFTER_E4}\nThat is my answer.",
    f"  FINAL ANSWER:   {AFTER_E4.replace(' ', '   ')}  ",
    f"FINAL ANSWER:\t{AFTER_E4.replace(' ', chr(9))}",
])
def test_chess_answers_the_evaluator_reads(response):
    assert parse_chess_answer(response) == AFTER_E4


@pytest.mark.parametrize("response", [
    f"FINAL ANSWER: {AFTER_E4}!",                          # protocol: nothing but SPACED_CHARS is removed
    f"FINAL ANSWER: ${AFTER_E4}$",
    f"FINAL ANSWER: <{AFTER_E4}>",
    f"FINAL ANSWER: _{AFTER_E4}_",
    f"FINAL ANSWER: \u201c{AFTER_E4}\u201d",               # curly quotes
    f"FINAL ANSWER: \u2018{AFTER_E4}\u2019",
    f"FINAL ANSWER: {AFTER_E4}?",
    f"FINAL ANSWER: #{AFTER_E4}",
    f"FINAL ANSWER: |{AFTER_E4}|",
    f"FINAL ANSWER: \\text{AFTER_E4}",                     # only \boxed is a command the rule removes
    f"FINAL ANSWER: \u00ab{AFTER_E4}\u00bb",
    f"FINAL ANSWER: ~{AFTER_E4}",
    "FINAL ANSWER: " + "/".join(E4_FIELDS),
    "FINAL ANSWER: " + "-".join(E4_FIELDS),
])
def test_chess_answers_touching_other_characters_do_not_parse(response):
    assert parse_chess_answer(response) is None


def test_only_the_touching_token_breaks():
    # "!" spoils the last field only when it touches it; a separate "!" token is just another token.
    assert parse_chess_answer(f"FINAL ANSWER: {AFTER_E4} !") == AFTER_E4
    assert parse_chess_answer(f"FINAL ANSWER! {AFTER_E4}") == AFTER_E4


def test_spaced_chars_are_exactly_the_protocol_set():
    assert sorted(SPACED_CHARS) == sorted("`*[](){}'\",;:.")
    assert answer_tokens("**FINAL ANSWER:** `8/8 w - -.`") == ["FINAL", "ANSWER", "8/8", "w", "-", "-"]
    assert answer_tokens("Q~/8 $x$ <y> _z_ a!") == ["Q~/8", "$x$", "<y>", "_z_", "a!"]
    assert answer_tokens("\\boxed{a}\\boxedb\\text{c}") == ["a", "b\\text", "c"]


# --- chess: which fields python-chess accepts --------------------------------------------------------------

@pytest.mark.parametrize("response", [
    "",
    None,
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR",  # placement only
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq -",  # four fields: no six-token window
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPPP/RNBQKBNR b KQkq - 0 1",  # 9 columns
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP b KQkq - 0 1",  # 7 ranks
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR x KQkq - 0 1",  # bad turn
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR B KQkq - 0 1",  # turn is case-sensitive
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq e9 0 1",  # bad en passant
    "FINAL ANSWER: rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - -1 1",  # negative clock
    "FINAL ANSWER: rnbqkbnr/pppppppp/44/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1",  # two digits
    "FINAL ANSWER: [FEN HERE]",
])
def test_chess_invalid_answers(response):
    assert parse_chess_answer(response) is None


def test_python_chess_decides_validity():
    # python-chess accepts positions it would not call legal (no kings) and clocks int() reads.
    for fen in ("8/8/8/8/8/8/8/8 w - - 0 1", "8/8/8/8/8/8/8/8 w - - 0 +1", "8/8/8/8/8/8/8/8 w - - 1_0 00",
                "Q~7/8/8/8/8/8/8/8 w - - 0 1", "\u212a7/8/8/8/8/8/8/8 w - - 0 1"):
        assert parse_chess_answer(f"FINAL ANSWER: {fen}") == fen


def test_a_seventh_token_after_the_fen_is_not_a_second_candidate():
    assert parse_chess_answer(f"FINAL ANSWER: {AFTER_E4} 5") == AFTER_E4
    assert parse_chess_answer(f"FINAL ANSWER: {AFTER_E4} (move 1)") == AFTER_E4


# --- shell -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("answer,expected", [
    ("2", 2), ("2.", 2), ("2!", 2), ("shell 2", 2), ("Shell #2", 2), ("choice 2", 2), ("candidate 3", 3),
    ("[2]", 2), ("**2**", 2), ("SHELL 1", 1), ("shell2", 2), ("shell#3", 3), ("shell # 3.", 3), ("`3`", 3),
    ("\\boxed{3}", 3), ("{2}", 2), ("[[1]]", 1), ("**shell 2**", 2), ("Choice   #  1!", 1), ("sh*ell 2", 2),
])
def test_shell_answers_after_the_marker(answer, expected):
    assert parse_shell_answer(f"FINAL ANSWER: {answer}") == expected
    assert parse_shell_answer(f"Reasoning first.\nfinal answer:{answer}\n") == expected
    assert parse_shell_answer(answer) == expected  # no marker: the whole stripped response


@pytest.mark.parametrize("answer", [
    "#2", "(2)", "2)", "'2'", "\"2\"", "position 2", "The ball is under shell 2.", "1 or 2", "2 \u2705", "0", "4",
    "2.5", "12", "02", "-1", "two", "2..", "2!.", "shell", "shells 2", "shell: 2", "ball 2", "2, 3", "\u0662",
    "I considered shell 2 but cannot determine the answer.", "2 (the ball moved twice)",
])
def test_shell_non_answers(answer):
    assert parse_shell_answer(f"FINAL ANSWER: {answer}") is None
    assert parse_shell_answer(answer) is None


@pytest.mark.parametrize("response", [
    "**FINAL ANSWER**: 2", "FINAL ANSWER 2", "final answer is 2", "FINAL ANSWER - 2", "FINAL_ANSWER: 2",
    "The FINAL ANSWER: The ball is under shell 2.", "FINAL ANSWER: The ball is under shell 2.", "",
    "   \n\t ", None, "FINAL ANSWER:", "FINAL ANSWER:   \n  ",
])
def test_shell_markers_the_evaluator_does_not_see(response):
    assert parse_shell_answer(response) is None


def test_shell_marker_swallows_whitespace_and_newlines():
    assert parse_shell_answer("FINAL ANSWER:\n2") == 2
    assert parse_shell_answer("FINAL ANSWER:\n\n  3\nbecause 3 swap 1") == 3
    assert parse_shell_answer("FINAL\nANSWER\t:\n1") == 1
    assert parse_shell_answer("final   answer   :   2") == 2
    assert parse_shell_answer("FINAL ANSWER: 2\nand more text") == 2  # only the first line after the marker


def test_shell_last_marker_wins():
    assert parse_shell_answer("FINAL ANSWER: 1\nFINAL ANSWER: 3\nbecause 3 swap 1 happened") == 3
    assert parse_shell_answer("FINAL ANSWER: 2\nFINAL ANSWER: 1 or 3") is None
    assert parse_shell_answer("FINAL ANSWER: 2\nFINAL ANSWER:") is None
    assert parse_shell_answer("FINAL ANSWER: FINAL ANSWER: 2") == 2


def test_shell_without_marker_reads_the_whole_response():
    assert parse_shell_answer("  3\n") == 3
    assert parse_shell_answer("2\nbecause I tracked it") is None
    assert parse_shell_answer("The ball ends under shell 2.") is None
    assert parse_shell_answer("Start at 1, then 1 swap 2 gives 2") is None


def test_shell_require_marker_and_choices():
    assert parse_shell_answer("2", require_marker=True) is None
    assert parse_shell_answer("FINAL ANSWER: 2", require_marker=True) == 2
    assert parse_shell_answer("FINAL ANSWER: 4") is None
    assert parse_shell_answer("FINAL ANSWER: 4", num_choices=4) == 4
    with pytest.raises(ValueError, match="num_choices"):
        parse_shell_answer("2", num_choices=10)


# --- inputs of every shape ---------------------------------------------------------------------------------

def test_conversational_completions_are_read():
    parts = [{"role": "assistant", "content": [{"type": "text", "text": "FINAL ANSWER: "},
                                               {"type": "text", "text": AFTER_E4}]}]
    assert parse_chess_answer(parts) == AFTER_E4
    assert parse_shell_answer([{"role": "assistant", "content": "FINAL ANSWER: 3"}]) == 3
    assert parse_shell_answer([{"role": "user", "content": "FINAL ANSWER: 3"}]) is None
    assert parse_shell_answer({"role": "assistant", "content": "FINAL ANSWER: 1"}) == 1
    assert parse_shell_answer(b"FINAL ANSWER: 2") == 2
    # two assistant messages are joined by a newline, so the answer of the last one counts
    two = [{"role": "assistant", "content": "FINAL ANSWER: 1"}, {"role": "assistant", "content": "FINAL ANSWER: 2"}]
    assert parse_shell_answer(two) == 2


@pytest.mark.parametrize("value", [None, 3, 2.0, object(), [None], [{"content": 5}], {"text": "2"}, b"\xff\xfe"])
def test_non_text_inputs_give_no_answer(value):
    assert parse_chess_answer(value) is None
    assert parse_shell_answer(value) is None


def test_huge_responses_are_read_whole():
    filler = "x" * (1 << 20)
    assert completion_text(filler) == filler
    assert parse_chess_answer(filler + f"\nFINAL ANSWER: {AFTER_E4}") == AFTER_E4
    # an answer followed by a long tail still counts: nothing is cut
    assert parse_chess_answer(f"FINAL ANSWER: {AFTER_E4}\n" + filler) == AFTER_E4
    assert parse_chess_answer(f"FINAL ANSWER: {AFTER_E4}\n" + "\u00e9" * (1 << 20)) == AFTER_E4
    assert parse_shell_answer("FINAL ANSWER: 2\n" + filler) == 2
    assert parse_shell_answer(filler + "\nFINAL ANSWER: 2") == 2
    nested = [{"role": "assistant", "content": [{"type": "text", "text": f"FINAL ANSWER: 3\n{filler}"}]}]
    assert parse_shell_answer(nested) == 3
    assert parse_shell_answer(b"FINAL ANSWER: 1\n" + b"y" * (1 << 20)) == 1


def test_long_runs_of_whitespace_stay_linear():
    # Patterns with two adjacent \s* would try every split of the run; these finish at once.
    run = " " * 200_000
    assert parse_shell_answer(f"FINAL ANSWER: shell{run}#{run}2") == 2
    assert parse_shell_answer(f"FINAL ANSWER: shell{run}x") is None
    assert parse_shell_answer(f"shell{run}{run}") is None
    assert parse_shell_answer(("final" + run) * 5 + "answer") is None
    assert parse_chess_answer(f"FINAL ANSWER{run}" + "/" * 10) is None
