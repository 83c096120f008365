"""Text corpus the tiny models' tokenizers are trained on: benchmark prompts, games, swaps, answers."""

from __future__ import annotations

import random

import chess

from data_gen.prompts import FINAL_QUESTIONS, IMAGE_CAPTIONS, INSTRUCTIONS, PERCEPTION_TEXTS

CHESS_INSTRUCTION = INSTRUCTIONS["chess"]
SHELL_INSTRUCTION = INSTRUCTIONS["shell"]
# Every fixed line of the benchmark prompts, taken from the prompt builder so the two never drift apart.
PROMPT_LINES = (
    CHESS_INSTRUCTION,
    SHELL_INSTRUCTION,
    FINAL_QUESTIONS[("chess", "zero-shot")],
    FINAL_QUESTIONS[("chess", "chain-of-thought")],
    FINAL_QUESTIONS[("chess", "fen-trace")],
    FINAL_QUESTIONS[("shell", "zero-shot")],
    FINAL_QUESTIONS[("shell", "chain-of-thought")],
    "The initial state is: ",
    "Here are the moves played:",
    IMAGE_CAPTIONS["chess"],
    IMAGE_CAPTIONS["shell"],
    *(f"{before.strip()} {after.strip()}" for before, after in PERCEPTION_TEXTS.values()),
    "You are a helpful assistant.",
)

SWAPS = ("1 swap 2", "1 swap 3", "2 swap 3")

# Fixed phrases that become single tokens: the benchmark's boilerplate and the demonstrations' line
# prefixes. A model with a few million parameters then spends its context and compute on what varies
# (states and actions), which shortens a ten-swap shell prompt plus trace about threefold.
def _phrases(line: str) -> tuple[str, ...]:
    # A perception prompt has its image between two text parts, so each part is a phrase of its own.
    for before, after in PERCEPTION_TEXTS.values():
        if line == f"{before.strip()} {after.strip()}":
            return before.strip(), after.strip()
    return (line.strip(),)


PHRASES = tuple(phrase for line in PROMPT_LINES for phrase in _phrases(line)) + (
    "Here are the moves played:",
    "Start: ball under shell ",
    ", ball under shell ",
    ": ball under shell ",
    "Move ",
    " swap ",
    "FINAL ANSWER: ",
    "BOARD_AFTER_MOVE_",
    "MOVE_",
    # the shell `update` demonstration's step `1 swap 2: ball 1 -> 2` is four tokens, as many as the prompt's
    # line of that swap: `1`, ` swap `, `2: ball 1` (the second shell and the old position) and ` -> 2` with its
    # newline (the new position, predicted right after the old one)
    *(f"{shell}: ball {before}" for shell in (1, 2, 3) for before in (1, 2, 3)),
    *(f" -> {after}\n" for after in (1, 2, 3)),
    # `numbered-update` steps (`Move 1: image 1: green shells are 1 and 2, so 1 swap 2 with ball 1 -> 2`), eleven
    # tokens: the step's number, its image's, the two green shells read from it, the swap with the old position,
    # then the new position
    *(f"Move {i}: " for i in range(1, 11)),
    *(f"image {i}: " for i in range(1, 11)),
    "green ", "shells ", "are ", " and ", ", so ",
    *(f"{swap} with ball {before}" for swap in SWAPS for before in (1, 2, 3)),
    # chess `update` steps (`e2e4 P: 2 PPPPPPPP -> PPPP1PPP, 4 8 -> 4P3`): the moved piece with its colon, the arrow
    # and the comma each one token
    *(f" {piece}: " for piece in "PNBRQKpnbrqk"),
    " -> ",
    ", ",
)


def _random_game_lines(rng: random.Random, plies: int) -> list[str]:
    board = chess.Board()
    lines = [f"The initial state is: {board.fen()}"]
    for ply in range(1, plies + 1):
        moves = list(board.legal_moves)
        if not moves:
            break
        move = rng.choice(moves)
        board.push(move)
        placement = board.board_fen()
        lines.append(move.uci())
        lines.append(f"BOARD_AFTER_MOVE_{ply}: {placement}")
        lines.append(f"MOVE_{ply}: {move.uci()}, BOARD_AFTER_MOVE_{ply}: {placement}")
    lines.append(f"FINAL ANSWER: {board.fen()}")
    return lines


def _random_shell_lines(rng: random.Random, swaps: int) -> list[str]:
    ball = rng.randint(1, 3)
    lines = [f"The initial state is: {ball}", f"Start: ball under shell {ball}"]
    for step in range(1, swaps + 1):
        swap = rng.choice(SWAPS)
        x, y = int(swap[0]), int(swap[-1])
        ball = y if ball == x else x if ball == y else ball
        lines.append(swap)
        lines.append(f"Move {step}: ball under shell {ball}")
        lines.append(f"Move {step}: {swap}, ball under shell {ball}")
    lines.append(f"FINAL ANSWER: {ball}")
    return lines


def build_corpus(seed: int = 0, games: int = 60, shell_rounds: int = 60) -> list[str]:
    """Lines covering every string the pipeline feeds the tiny models or asks them to write."""
    rng = random.Random(seed)
    lines = list(PROMPT_LINES) * 20
    for _ in range(games):
        lines.extend(_random_game_lines(rng, plies=rng.randint(5, 40)))
    for _ in range(shell_rounds):
        lines.extend(_random_shell_lines(rng, swaps=rng.randint(5, 30)))
    return lines
