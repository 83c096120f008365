"""Answer parsers: the MET-Bench evaluator's rules, read from its protocol rule by rule.

Chess: split the response with str.splitlines() and walk the lines from the last one upward (the whole
response, never a tail). Skip a line unless it contains "final answer" (any case). In the line, replace
`\\boxed{` and `\\boxed` by a space, then each of SPACED_CHARS by a space; nothing else is removed (a FEN
touching `!`, `$`, `<`, `_` or a curly quote does not parse). Split on whitespace: every six consecutive
tokens that python-chess accepts (`chess.Board(fen)` raises nothing) are a candidate, and the line is the
answer when it holds exactly one; otherwise go on upward.

Shell: strip the response; after the last match of `final\\s+answer\\s*:\\s*` (any case; the marker swallows
newlines, so "FINAL ANSWER:\\n2" reads 2) strip and keep the first line; with no marker keep the whole
stripped response. Remove `\\boxed`, then the characters `` ` * { } [ ] ``, then strip. What is left must
match whole `(?:(?:choice|candidate|shell)\\s*#?\\s*)?([1-3])[.!]?` (any case): "2", "2.", "shell 2",
"Shell #2", "[2]", "**2**" are answers; "#2", "(2)", "'2'", "position 2", "1 or 2", "2.5" are not.

Inputs of any type are accepted; anything that is not an answer gives None.
"""

import re

from .fen import accepts_fen, cached
from .text import completion_text

CHESS_MARKER = "final answer"
# Turned into spaces anywhere in a chess answer line, after `\boxed{` and `\boxed`.
SPACED_CHARS = "`*[](){}'\",;:."
_TO_SPACE = str.maketrans(dict.fromkeys(SPACED_CHARS, " "))
_TO_SPACE_BYTES = bytes.maketrans(SPACED_CHARS.encode("ascii"), b" " * len(SPACED_CHARS))
# Line boundaries of str.splitlines() other than "\n" that are ASCII (the others only occur in non-ASCII text).
_RARE_LINE_BREAK = re.compile("[\r\x0b\x0c\x1c\x1d\x1e]")

_SHELL_MARKER = re.compile(r"final\s+answer\s*:\s*", re.IGNORECASE)
_SHELL_REMOVED = str.maketrans(dict.fromkeys("`*{}[]"))


def _shell_answer_pattern(num_choices: int) -> re.Pattern:
    # `\s*#?\s*` written as `\s*(?:#\s*)?`: the same strings, without trying every split of a long run of
    # whitespace between two `\s*` (quadratic in its length).
    return re.compile(rf"(?:(?:choice|candidate|shell)\s*(?:#\s*)?)?([1-{num_choices}])[.!]?", re.IGNORECASE)


_SHELL_ANSWERS = {n: _shell_answer_pattern(n) for n in range(1, 10)}


def answer_tokens(line: str) -> list[str]:
    """The whitespace-separated tokens of a chess answer line, `\\boxed` and SPACED_CHARS turned into spaces."""
    if "\\boxed" in line:
        line = line.replace("\\boxed{", " ").replace("\\boxed", " ")
    if line.isascii():  # the same mapping on bytes, about ten times faster than str.translate
        return line.encode("ascii").translate(_TO_SPACE_BYTES).decode("ascii").split()
    return line.translate(_TO_SPACE).split()


def fens_in_tokens(tokens: list[str]) -> list[str]:
    """Every six-token window that python-chess accepts as a FEN, joined by single spaces.

    The checks before accepts_fen are ones python-chess also makes (a turn field of exactly "w" or "b", a
    placement of eight ranks), so they change no answer, they only skip hopeless windows.
    """
    found = []
    for i in range(len(tokens) - 5):
        if "/" in tokens[i] and tokens[i + 1] in ("w", "b") and tokens[i].count("/") == 7:
            candidate = " ".join(tokens[i:i + 6])
            if accepts_fen(candidate):
                found.append(candidate)
    return found


def _marker_lines_from_bottom(text: str):
    """The lines (as str.splitlines() cuts them) whose lower() contains the chess marker, last one first.

    The protocol says "any case"; str.lower() is the stricter reading of it than a case-insensitive regex
    (which would also take a dotless "ı" or a long "ſ" for the ASCII letters).
    """
    lowered = text.lower()
    if CHESS_MARKER not in lowered:  # lower() of the whole text contains the lower() of each line
        return
    if not text.isascii():  # lower() may change lengths (İ -> i̇), and more characters end lines
        for line in reversed(text.splitlines()):
            if CHESS_MARKER in line.lower():
                yield line
        return
    # lower() keeps positions in ASCII text: jump from marker to marker along the "\n"-separated segments.
    # A marker holds no line break, so the lines holding one lie inside the segments holding one; a segment
    # with another ASCII line break is cut by splitlines() itself.
    pos = lowered.rfind(CHESS_MARKER)
    while pos >= 0:
        start = text.rfind("\n", 0, pos) + 1
        end = text.find("\n", pos)
        segment = text[start:] if end < 0 else text[start:end]
        if _RARE_LINE_BREAK.search(segment):
            for line in reversed(segment.splitlines()):
                if CHESS_MARKER in line.lower():
                    yield line
        else:
            yield segment
        pos = lowered.rfind(CHESS_MARKER, 0, start)


def parse_chess_answer(response) -> str | None:
    """The predicted FEN (its six tokens joined by single spaces), or None when there is no valid answer."""
    for line in _marker_lines_from_bottom(completion_text(response)):
        if line.count("/") >= 7:  # a candidate's placement has seven; neither rule below adds or removes one
            fen = _short_line_fen(line) if len(line) <= _CACHED_LINE_CHARS else _line_fen(line)
            if fen is not None:
                return fen
    return None


def _line_fen(line: str) -> str | None:
    """The line's one candidate FEN, or None when it holds none or several."""
    fens = fens_in_tokens(answer_tokens(line))
    return fens[0] if len(fens) == 1 else None


# Answer lines repeat across a GRPO group: short ones are remembered (long ones would fill memory).
_CACHED_LINE_CHARS = 400
_short_line_fen = cached()(_line_fen)


def shell_marker_end(text: str) -> int | None:
    """Where the text after the last shell marker starts, or None without a marker."""
    last = None
    for last in _SHELL_MARKER.finditer(text):
        pass
    return None if last is None else last.end()


def _shell_candidate(text: str, require_marker: bool) -> str | None:
    text = text.strip()
    end = shell_marker_end(text)
    if end is None:
        return None if require_marker else text
    # "Keep the first line": str.splitlines(), the line rule the protocol names for chess.
    lines = text[end:].strip().splitlines()
    return lines[0] if lines else ""


def parse_shell_answer(response, num_choices: int = 3, require_marker: bool = False) -> int | None:
    """The predicted shell (1..num_choices), or None when the response holds no answer.

    With require_marker=True, a response without a "final answer:" marker gives None.
    """
    if not isinstance(num_choices, int) or not 1 <= num_choices <= 9:
        raise ValueError(f"num_choices must be 1-9, got {num_choices!r}")
    candidate = _shell_candidate(completion_text(response), require_marker)
    if not candidate:
        return None
    if "\\boxed" in candidate:
        candidate = candidate.replace("\\boxed", "")
    match = _SHELL_ANSWERS[num_choices].fullmatch(candidate.translate(_SHELL_REMOVED).strip())
    return int(match.group(1)) if match else None
