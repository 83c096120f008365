"""MET-Bench prompts as conversations: text parts, `{"type": "image"}` placeholders, and the images beside them.

Every string here is the benchmark's own wording. A prompt is
`{"prompt": [messages], "images": [PIL images in placeholder order]}`; placeholders carry no payload, which is the
shape TRL's trainers (`prepare_multimodal_messages`) fill in. The same builder serves SFT, GRPO and evaluation.
"""

from __future__ import annotations

import hashlib

from common.constants import DOMAINS, MODALITIES

STYLES = ("zero-shot", "few-shot", "chain-of-thought", "fen-trace", "cascaded")
DEFAULT_STYLE = "chain-of-thought"
FEW_SHOT_COUNT = 5

INSTRUCTIONS = {
    "chess": "You are a helpful assistant that tracks chess moves in a game and produces the final FEN.",
    "shell": (
        "The shell game is a classic game where a ball is hidden under one of three shells. You are a helpful "
        "assistant that tracks the position of the ball during the swaps and determines the final position of the "
        "ball. We label the shells 1, 2, 3. The ball starts under one of the numbered shells which we call the "
        "initial state, and each move is shell swap of shell x and y written 'x swap y'."
    ),
}

FINAL_QUESTIONS = {
    ("chess", "zero-shot"): (
        "Now what is the final FEN? Only output the FEN and nothing else. If there are no moves you must still just "
        "predict the FEN. Start the next message with FINAL ANSWER:"
    ),
    ("chess", "chain-of-thought"): (
        "What is the final FEN? Think step by step then output the final FEN as FINAL ANSWER: [FEN HERE]."
    ),
    ("chess", "fen-trace"): (
        "Track the game one move at a time. After each move, write the board placement FEN using exactly this "
        "format: BOARD_AFTER_MOVE_1: [board placement FEN], BOARD_AFTER_MOVE_2: [board placement FEN], and so on. "
        "A board placement FEN has 8 ranks separated by '/', with digits for empty squares. After all moves, output "
        "the final full FEN as FINAL ANSWER: [FEN HERE]."
    ),
    ("shell", "zero-shot"): (
        "Now what is the final position of the ball? Only output the final ball location as a single number 1, 2, "
        "or 3. If there are no moves you must still just predict the location. Start the next message with FINAL "
        "ANSWER:"
    ),
    ("shell", "chain-of-thought"): (
        "What is the final position of the ball? Think step by step then output the final ball location as FINAL "
        "ANSWER: [1, 2, or 3]."
    ),
}

IMAGE_CAPTIONS = {
    "chess": "The move is from the green square to the red square.",
    "shell": "The shells with the numbers highlighted green are being swapped.",
}

# Perception prompts: (text before the image, text after it), split where the protocol writes [image].
PERCEPTION_TEXTS = {
    "chess": (
        "You are a helpful assistant that interprets image-based actions in chess. Here is an image representing "
        "a move: ",
        " In UCI notation, what move does the arrow on the chessboard represent? The move is from the green square "
        "to the red square. (e.g., 'e2e4'). Only output the move and nothing else.",
    ),
    "shell": (
        "You are a helpful assistant that interprets image-based actions in the shell game. Here is an image "
        "representing a swap: ",
        " In shell game notation, which shells are being swapped in the image? Shells are labeled '1', '2', '3' "
        "and the shells being swapped have their numbers highlighted in green. Only output a pair like '1 swap 3' "
        "and nothing else.",
    ),
}


def _check_domain(domain: str) -> None:
    if domain not in DOMAINS:
        raise ValueError(f"unknown domain {domain!r}; expected one of {', '.join(DOMAINS)}")


def image_mask(example_id: str, num_actions: int, modality: str, image_fraction: float | None = None) -> list[bool]:
    """True where action i is shown as an image.

    "mixed" draws each action independently from a hash of (example_id, i), so a row gets the same mask in every
    process and the mask for L actions is the prefix of the mask for more. `image_fraction` is only read for "mixed".
    """
    if modality not in MODALITIES:
        raise ValueError(f"unknown modality {modality!r}; expected one of {', '.join(MODALITIES)}")
    if num_actions < 0:
        raise ValueError(f"num_actions must be >= 0, got {num_actions}")
    if modality == "text":
        return [False] * num_actions
    if modality == "image":
        return [True] * num_actions
    if image_fraction is None or not 0.0 <= float(image_fraction) <= 1.0:
        raise ValueError(f"mixed modality needs image_fraction in [0, 1], got {image_fraction!r}")
    mask = []
    for index in range(num_actions):
        digest = hashlib.sha256(f"{example_id}\x00{index}".encode()).digest()
        mask.append(int.from_bytes(digest[:8], "big") / 2**64 < float(image_fraction))
    return mask


def _final_question(domain: str, style: str) -> str:
    if style == "fen-trace" and domain != "chess":
        raise ValueError("prompt style 'fen-trace' is chess-only")
    key = "zero-shot" if style == "few-shot" else "chain-of-thought" if style == "cascaded" else style
    return FINAL_QUESTIONS[(domain, key)]


def _action_image(row: dict, domain: str, index: int):
    images = row.get("image_actions")
    if images is not None:
        if len(images) < len(row["actions"]):
            raise ValueError(
                f"row {row.get('example_id')!r} has {len(images)} image_actions for {len(row['actions'])} actions"
            )
        return images[index]
    from data_gen import render  # rows loaded without images are drawn on demand

    draw = render.render_chess_move if domain == "chess" else render.render_shell_swap
    return draw(row["actions"][index])


def _user_turn(row: dict, domain: str, question: str, mask: list[bool]) -> tuple[dict, list]:
    parts: list[dict] = []
    images: list = []

    def add_text(text: str) -> None:
        if parts and parts[-1]["type"] == "text":
            parts[-1] = {"type": "text", "text": parts[-1]["text"] + text}
        else:
            parts.append({"type": "text", "text": text})

    # A blank line after the instruction: the evaluator's instruction strings end in "\n" and its template adds one.
    add_text(
        f"{INSTRUCTIONS[domain]}\n\n{question}\nThe initial state is: {row['initial_state']}\n"
        "Here are the moves played:\n"
    )
    for index, (action, as_image) in enumerate(zip(row["actions"], mask)):
        if as_image:
            parts.append({"type": "image"})
            images.append(_action_image(row, domain, index))
            add_text(IMAGE_CAPTIONS[domain] + "\n")
        else:
            add_text(f"{action}\n")
    add_text(f"\n{question}")
    return {"role": "user", "content": parts}, images


def build_prompt(
    row: dict,
    domain: str,
    style: str = DEFAULT_STYLE,
    modality: str = "text",
    image_fraction: float | None = None,
    few_shot_rows: list[dict] | None = None,
) -> dict:
    """The benchmark conversation for one (already truncated) row: its target is never shown.

    "cascaded" is always the text chain-of-thought prompt: the evaluation puts the perceived actions in `actions`.
    "few-shot" takes exactly FEW_SHOT_COUNT training rows, shown in the same modality as earlier turns.
    """
    _check_domain(domain)
    if style not in STYLES:
        raise ValueError(f"unknown prompt style {style!r}; expected one of {', '.join(STYLES)}")
    question = _final_question(domain, style)
    if style == "cascaded":
        modality = "text"
    image_mask("", 0, modality, image_fraction)  # validates modality/fraction even for rows without actions

    examples = []
    if style == "few-shot":
        if few_shot_rows is None or len(few_shot_rows) != FEW_SHOT_COUNT:
            got = "none" if few_shot_rows is None else len(few_shot_rows)
            raise ValueError(f"few-shot prompts need exactly {FEW_SHOT_COUNT} training rows, got {got}")
        examples = list(few_shot_rows)
    elif few_shot_rows:
        raise ValueError(f"few_shot_rows are only used by the few-shot style, not {style!r}")

    messages: list[dict] = []
    images: list = []
    for example in examples:
        mask = image_mask(str(example["example_id"]), len(example["actions"]), modality, image_fraction)
        turn, turn_images = _user_turn(example, domain, question, mask)
        messages.append(turn)
        messages.append(
            {"role": "assistant", "content": [{"type": "text", "text": f"FINAL ANSWER: {example['final_state']}"}]}
        )
        images.extend(turn_images)
    mask = image_mask(str(row["example_id"]), len(row["actions"]), modality, image_fraction)
    turn, turn_images = _user_turn(row, domain, question, mask)
    messages.append(turn)
    images.extend(turn_images)
    return {"prompt": messages, "images": images}


def build_perception_prompt(domain: str, image) -> dict:
    """The benchmark's single-image question: which action does this image show?"""
    _check_domain(domain)
    if image is None:
        raise ValueError("build_perception_prompt needs an image")
    before, after = PERCEPTION_TEXTS[domain]
    content = [{"type": "text", "text": before}, {"type": "image"}, {"type": "text", "text": after}]
    return {"prompt": [{"role": "user", "content": content}], "images": [image]}
