"""Text corpus the tiny models' tokenizers are trained on: benchmark prompts, games, swaps, answers."""

from __future__ import annotations

import random

import chess

from data_gen.prompts import PERCEPTION_TEXTS

CHESS_INSTRUCTION = "You are a helpful assistant that tracks chess moves in a game and produces the final FEN."
SHELL_INSTRUCTION = (
    "The shell game is a classic game where a ball is hidden under one of three shells. You are a helpful "
    "assistant that tracks the position of the ball during the swaps and determines the final position of the "
    "ball. We label the shells 1, 2, 3. The ball starts under one of the numbered shells which we call the initial "
    "state, and each move is shell swap of shell x and y written 'x swap y'."
)
PROMPT_LINES = (
    CHESS_INSTRUCTION,
    SHELL_INSTRUCTION,
    "Now what is the final FEN? Only output the FEN and nothing else. If there are no moves you must still just "
    "predict the FEN. Start the next message with FINAL ANSWER:",
    "What is the final FEN? Think step by step then output the final FEN as FINAL ANSWER: [FEN HERE].",
    "Track the game one move at a time. After each move, write the board placement FEN using exactly this format: "
    "BOARD_AFTER_MOVE_1: [board placement FEN], BOARD_AFTER_MOVE_2: [board placement FEN], and so on. A board "
    "placement FEN has 8 ranks separated by '/', with digits for empty squares. After all moves, output the final "
    "full FEN as FINAL ANSWER: [FEN HERE].",
    "Now what is the final position of the ball? Only output the final ball location as a single number 1, 2, or 3. "
    "If there are no moves you must still just predict the location. Start the next message with FINAL ANSWER:",
    "What is the final position of the ball? Think step by step then output the final ball location as "
    "FINAL ANSWER: [1, 2, or 3].",
    "The initial state is: ",
    "Here are the moves played:",
    "The move is from the green square to the red square.",
    "The shells with the numbers highlighted green are being swapped.",
    "You are a helpful assistant that interprets image-based actions in chess. Here is an image representing a "
    "move: In UCI notation, what move does the arrow on the chessboard represent? The move is from the green square "
    "to the red square. (e.g., 'e2e4'). Only output the move and nothing else.",
    "You are a helpful assistant that interprets image-based actions in the shell game. Here is an image "
    "representing a swap: In shell game notation, which shells are being swapped in the image? Shells are labeled "
    "'1', '2', '3' and the shells being swapped have their numbers highlighted in green. Only output a pair like "
    "'1 swap 3' and nothing else.",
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
