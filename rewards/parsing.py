"""Answer parsers, following the MET-Bench parsing rules.

Chess: read the lines from the last one upward and take the first line that contains
"final answer" (any case) and holds exactly one six-field FEN that python-chess accepts,
once markdown and punctuation around its whitespace-separated tokens are removed.

Shell: take the first line after the last "final answer:" marker (any case; markdown such as
"**FINAL ANSWER**:" is allowed around the colon), or the whole response when there is no marker;
remove markdown, LaTeX commands such as \\boxed{} and brackets; the text must then hold exactly one
number, and that number must be a choice (1, 2 or 3). "choice 2", "shell 2", "#2" and "2." are
accepted; "1 or 2", "0", "2.5", "12" and "-1" are not.

Inputs of any type are accepted; anything that is not an answer gives None. Long inputs are cut to
their last MAX_RESPONSE_CHARS characters first.
"""

import re

from .fen import accepts_fen
from .text import completion_text

_CHESS_MARKER = "final answer"
# Line boundaries of str.splitlines() other than "\n" (the non-ASCII ones only occur in non-ASCII text).
_RARE_LINE_BREAKS = ("\r", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e")
# Removed from both ends of every token: markdown, brackets, quotes and sentence punctuation.
# "-" (an empty castling / en-passant field), "/" and "~" (a promoted piece) belong to FENs and stay.
TOKEN_STRIP = "*_`'\"[](){}<>.,;:!?|$\\#=\u201c\u201d\u2018\u2019\u00ab\u00bb"
_LATEX_COMMAND = re.compile(r"\\[A-Za-z]+")

_SHELL_MARKER = re.compile(r"final[ \t]+answer[*_`~ \t]*:", re.IGNORECASE)
_SHELL_NOISE = re.compile(r"\\[A-Za-z]+|[*_`~\[\](){}<>\"'|$\\]")
# A number, with its sign when the sign does not join it to a preceding word ("shell-2" is 2).
_NUMBER = re.compile(r"(?:(?<![A-Za-z0-9])[-+\u2212])?[0-9]+(?:[.,][0-9]+)*")


def answer_tokens(line: str) -> list[str]:
    """The whitespace-separated tokens of a line, stripped of surrounding markdown and punctuation."""
    if "\\" in line:
        line = _LATEX_COMMAND.sub(" ", line)
    tokens = []
    for raw in line.split():
        token = raw.strip(TOKEN_STRIP)
        if token:
            tokens.append(token)
    return tokens


def fens_in_tokens(tokens: list[str]) -> list[str]:
    """Every six-token window that python-chess accepts as a FEN, joined by single spaces.

    The checks before accepts_fen are only ones python-chess also requires (8 rows, turn w/b),
    so they change no answer, they only skip hopeless windows.
    """
    found = []
    for i in range(len(tokens) - 5):
        if tokens[i + 1] in ("w", "b") and tokens[i].count("/") == 7:
            candidate = " ".join(tokens[i:i + 6])
            if accepts_fen(candidate):
                found.append(candidate)
    return found


def _marker_lines_from_bottom(text: str, lowered: str):
    """The lines (as str.splitlines() cuts them) that contain the chess marker, last one first."""
    if not text.isascii() or any(c in text for c in _RARE_LINE_BREAKS):
        for line in reversed(text.splitlines()):
            if _CHESS_MARKER in line.lower():
                yield line
        return
    # Only "\n" ends lines here, and lower() keeps positions: jump from marker to marker.
    pos = lowered.rfind(_CHESS_MARKER)
    while pos >= 0:
        start = text.rfind("\n", 0, pos) + 1
        end = text.find("\n", pos)
        yield text[start:] if end < 0 else text[start:end]
        pos = lowered.rfind(_CHESS_MARKER, 0, start)


def parse_chess_answer(response) -> str | None:
    """The predicted FEN (its six fields joined by single spaces), or None when there is no valid answer."""
    text = completion_text(response)
    lowered = text.lower()
    if _CHESS_MARKER not in lowered:
        return None
    for line in _marker_lines_from_bottom(text, lowered):
        if line.count("/") >= 7:
            fens = fens_in_tokens(answer_tokens(line))
            if len(fens) == 1:
                return fens[0]
    return None


def _shell_candidate(text: str) -> tuple[str, bool]:
    """The text the shell answer is read from, and whether it came after a marker."""
    last = None
    for last in _SHELL_MARKER.finditer(text):
        pass
    if last is None:
        return text, False
    rest = text[last.end():].splitlines()
    return (rest[0] if rest else ""), True


def parse_shell_answer(response, num_choices: int = 3, require_marker: bool = False) -> int | None:
    """The predicted shell (1..num_choices), or None when the answer is missing or ambiguous.

    With require_marker=True, a response without a "final answer:" marker gives None.
    """
    text = completion_text(response)
    candidate, marked = _shell_candidate(text)
    if require_marker and not marked:
        return None
    numbers = _NUMBER.findall(_SHELL_NOISE.sub(" ", candidate))
    if len(numbers) != 1 or not numbers[0].isdigit() or numbers[0].startswith("0"):
        return None
    choice = int(numbers[0])
    return choice if 1 <= choice <= num_choices else None
