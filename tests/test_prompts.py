import os
import subprocess
import sys

import chess
import datasets
import pytest
import trl
from PIL import Image
from transformers.utils.chat_template_utils import render_jinja_template
from trl.data_utils import prepare_multimodal_messages

from data_gen.prompts import (
    DEFAULT_STYLE,
    FEW_SHOT_COUNT,
    STYLES,
    build_perception_prompt,
    build_prompt,
    image_mask,
)

CHESS_OPENING = ["e2e4", "e7e5", "g1f3", "b8c6", "f1b5", "a7a6", "b5a4", "g8f6", "e1g1", "f8e7",
                 "f1e1", "b7b5", "a4b3", "d7d6", "c2c3", "e8g8", "h2h3", "c6a5", "b3c2", "c7c5"]
SHELL_SWAPS = ["1 swap 2", "2 swap 3", "1 swap 3"]
SHELL_INSTRUCTION = (
    "The shell game is a classic game where a ball is hidden under one of three shells. You are a helpful assistant "
    "that tracks the position of the ball during the swaps and determines the final position of the ball. We label "
    "the shells 1, 2, 3. The ball starts under one of the numbered shells which we call the initial state, and each "
    "move is shell swap of shell x and y written 'x swap y'."
)
SHELL_COT = ("What is the final position of the ball? Think step by step then output the final ball location as "
             "FINAL ANSWER: [1, 2, or 3].")
SHELL_ZERO_SHOT = ("Now what is the final position of the ball? Only output the final ball location as a single "
                   "number 1, 2, or 3. If there are no moves you must still just predict the location. Start the "
                   "next message with FINAL ANSWER:")
CHESS_INSTRUCTION = "You are a helpful assistant that tracks chess moves in a game and produces the final FEN."
CHESS_COT = ("What is the final FEN? Think step by step then output the final FEN as FINAL ANSWER: [FEN HERE].")
CHESS_ZERO_SHOT = ("Now what is the final FEN? Only output the FEN and nothing else. If there are no moves you must "
                   "still just predict the FEN. Start the next message with FINAL ANSWER:")
CHESS_FEN_TRACE = (
    "Track the game one move at a time. After each move, write the board placement FEN using exactly this format: "
    "BOARD_AFTER_MOVE_1: [board placement FEN], BOARD_AFTER_MOVE_2: [board placement FEN], and so on. A board "
    "placement FEN has 8 ranks separated by '/', with digits for empty squares. After all moves, output the final "
    "full FEN as FINAL ANSWER: [FEN HERE]."
)
CHESS_CAPTION = "The move is from the green square to the red square.\n"
SHELL_CAPTION = "The shells with the numbers highlighted green are being swapped.\n"
GEMMA3_TEMPLATE = open(os.path.join(os.path.dirname(trl.__file__), "chat_templates", "gemma3.jinja")).read()


def action_image(index: int) -> Image.Image:
    return Image.new("RGB", (24, 24), (index * 11 % 256, 40, 200))


def chess_row(num_actions: int = 10, example_id: str = "chess-0", images: bool = True) -> dict:
    board = chess.Board()
    states = [board.fen()]
    for move in CHESS_OPENING[:num_actions]:
        board.push_uci(move)
        states.append(board.fen())
    row = {"example_id": example_id, "initial_state": states[0], "actions": CHESS_OPENING[:num_actions],
           "states": states, "final_state": states[-1]}
    if images:
        row["image_actions"] = [action_image(i) for i in range(num_actions)]
    return row


def shell_row(num_actions: int = 10, example_id: str = "shell-0", start: int = 2, images: bool = True) -> dict:
    actions = [SHELL_SWAPS[(i * 7 + len(example_id)) % 3] for i in range(num_actions)]
    states = [start]
    for action in actions:
        a, b = int(action[0]), int(action[-1])
        ball = states[-1]
        states.append(b if ball == a else a if ball == b else ball)
    row = {"example_id": example_id, "initial_state": start, "actions": actions, "states": states,
           "final_state": states[-1]}
    if images:
        row["image_actions"] = [action_image(i) for i in range(num_actions)]
    return row


def user_texts(prompt: dict) -> list[str]:
    return [part["text"] for message in prompt["prompt"] for part in message["content"] if part["type"] == "text"]


def placeholder_count(prompt: dict) -> int:
    return sum(part["type"] == "image" for message in prompt["prompt"] for part in message["content"])


def render_gemma3(messages: list[dict]) -> str:
    rendered, _ = render_jinja_template([messages], chat_template=GEMMA3_TEMPLATE, add_generation_prompt=True,
                                        bos_token="<bos>")
    return rendered[0]


def test_style_names_and_default():
    assert STYLES == ("zero-shot", "few-shot", "chain-of-thought", "fen-trace", "cascaded")
    assert DEFAULT_STYLE == "chain-of-thought"


def test_shell_text_prompt_is_the_protocol_message():
    row = shell_row(3)
    prompt = build_prompt(row, "shell")
    expected = (f"{SHELL_INSTRUCTION}\n\n{SHELL_COT}\nThe initial state is: 2\nHere are the moves played:\n"
                + "".join(f"{a}\n" for a in row["actions"]) + f"\n{SHELL_COT}")
    assert prompt == {"prompt": [{"role": "user", "content": [{"type": "text", "text": expected}]}], "images": []}


@pytest.mark.parametrize("style,question", [("zero-shot", CHESS_ZERO_SHOT), ("chain-of-thought", CHESS_COT),
                                            ("fen-trace", CHESS_FEN_TRACE), ("cascaded", CHESS_COT)])
def test_chess_text_prompt_per_style(style, question):
    row = chess_row(2)
    prompt = build_prompt(row, "chess", style=style)
    expected = (f"{CHESS_INSTRUCTION}\n\n{question}\nThe initial state is: {row['initial_state']}\n"
                f"Here are the moves played:\ne2e4\ne7e5\n\n{question}")
    assert user_texts(prompt) == [expected]
    assert prompt["images"] == []


def test_shell_zero_shot_question():
    assert user_texts(build_prompt(shell_row(1), "shell", style="zero-shot"))[0].endswith("\n\n" + SHELL_ZERO_SHOT)


@pytest.mark.parametrize("domain,row,caption", [("chess", chess_row(2), CHESS_CAPTION),
                                                ("shell", shell_row(2), SHELL_CAPTION)])
def test_image_prompt_layout(domain, row, caption):
    prompt = build_prompt(row, domain, modality="image")
    content = prompt["prompt"][0]["content"]
    question = CHESS_COT if domain == "chess" else SHELL_COT
    assert [part["type"] for part in content] == ["text", "image", "text", "image", "text"]
    assert content[0]["text"].endswith("Here are the moves played:\n")
    assert content[2] == {"type": "text", "text": caption}
    assert content[4] == {"type": "text", "text": caption + "\n" + question}
    assert content[1] == {"type": "image"}  # no payload in the placeholder
    assert prompt["images"] == row["image_actions"]


def test_mixed_prompt_interleaves_text_and_images_in_mask_order():
    row = shell_row(12, example_id="mix-7")
    mask = image_mask("mix-7", 12, "mixed", 0.5)
    assert 0 < sum(mask) < 12
    prompt = build_prompt(row, "shell", modality="mixed", image_fraction=0.5)
    assert prompt["images"] == [img for img, shown in zip(row["image_actions"], mask) if shown]
    text = "".join(user_texts(prompt))
    for action, shown in zip(row["actions"], mask):
        if not shown:
            assert f"{action}\n" in text
    assert text.count(SHELL_CAPTION) == sum(mask)
    # consecutive text pieces are merged: text parts never touch each other
    types = [part["type"] for part in prompt["prompt"][0]["content"]]
    assert all(not (a == b == "text") for a, b in zip(types, types[1:]))


def test_cascaded_is_the_text_prompt_whatever_the_modality():
    row = chess_row(3)
    assert build_prompt(row, "chess", style="cascaded", modality="image") == build_prompt(row, "chess")


def test_shell_fen_trace_is_an_error():
    with pytest.raises(ValueError, match="chess-only"):
        build_prompt(shell_row(2), "shell", style="fen-trace")


@pytest.mark.parametrize("kwargs,message", [
    ({"style": "cot"}, "unknown prompt style"),
    ({"modality": "audio"}, "unknown modality"),
    ({"modality": "mixed"}, "image_fraction"),
    ({"modality": "mixed", "image_fraction": 1.5}, "image_fraction"),
    ({"style": "few-shot"}, "exactly 5"),
])
def test_bad_arguments_raise_one_clear_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        build_prompt(shell_row(2), "shell", **kwargs)
    with pytest.raises(ValueError, match="unknown domain"):
        build_prompt(shell_row(2), "minecraft")


def test_few_shot_turns_carry_their_own_images_in_order():
    shots = [shell_row(2, example_id=f"train-{i}", start=1 + i % 3) for i in range(FEW_SHOT_COUNT)]
    for i, shot in enumerate(shots):
        shot["image_actions"] = [action_image(100 + 2 * i), action_image(101 + 2 * i)]
    row = shell_row(2, example_id="test-0")
    prompt = build_prompt(row, "shell", style="few-shot", modality="image", few_shot_rows=shots)
    roles = [m["role"] for m in prompt["prompt"]]
    assert roles == ["user", "assistant"] * FEW_SHOT_COUNT + ["user"]
    for shot, answer in zip(shots, prompt["prompt"][1::2]):
        assert answer["content"] == [{"type": "text", "text": f"FINAL ANSWER: {shot['final_state']}"}]
    expected_images = [img for shot in shots for img in shot["image_actions"]] + row["image_actions"]
    assert prompt["images"] == expected_images
    assert placeholder_count(prompt) == len(prompt["images"])
    for turn in prompt["prompt"][::2]:
        assert turn["content"][-1]["text"].endswith("\n\n" + SHELL_ZERO_SHOT)
    with pytest.raises(ValueError, match="exactly 5"):
        build_prompt(row, "shell", style="few-shot", few_shot_rows=shots[:4])


@pytest.mark.parametrize("domain,make_row", [("chess", chess_row), ("shell", shell_row)])
@pytest.mark.parametrize("modality", ["text", "image", "mixed"])
def test_prompt_never_depends_on_the_target_or_later_states(domain, make_row, modality):
    row = make_row(10)
    prompt = build_prompt(row, domain, modality=modality, image_fraction=0.5)
    scrambled = dict(row, states=[row["states"][0]] + ["X"] * 10, final_state="X")
    assert build_prompt(scrambled, domain, modality=modality, image_fraction=0.5) == prompt
    if domain == "chess":
        text = "".join(user_texts(prompt))
        for later in row["states"][1:]:
            assert later.split()[0] not in text
    else:
        # shell states are single digits, so check the structure: the only state written is the initial one
        lines = "".join(user_texts(prompt)).split("\n")
        state_lines = [line for line in lines if line.startswith("The initial state is:")]
        assert state_lines == [f"The initial state is: {row['initial_state']}"]
        allowed = set(row["actions"]) | {SHELL_CAPTION.strip(), "", SHELL_COT, SHELL_INSTRUCTION,
                                         "Here are the moves played:", state_lines[0]}
        assert set(lines) <= allowed


@pytest.mark.parametrize("num_actions", [10, 20])
@pytest.mark.parametrize("domain,make_row", [("chess", chess_row), ("shell", shell_row)])
def test_many_image_prompts_fill_through_trl(domain, make_row, num_actions):
    prompt = build_prompt(make_row(num_actions), domain, modality="image")
    assert placeholder_count(prompt) == len(prompt["images"]) == num_actions
    filled = prepare_multimodal_messages(prompt["prompt"], images=prompt["images"])
    filled_images = [part["image"] for part in filled[0]["content"] if part["type"] == "image"]
    assert filled_images == prompt["images"]
    assert render_gemma3(prompt["prompt"]).count("<start_of_image>") == num_actions


def test_arrow_round_trip_keeps_prompts_usable():
    rows = [build_prompt(shell_row(10, example_id=f"rt-{i}"), "shell", modality="mixed", image_fraction=0.5)
            for i in range(3)]
    rows.append(build_prompt(shell_row(3, example_id="rt-text"), "shell"))
    dataset = datasets.Dataset.from_list(rows)
    for original, stored in zip(rows, dataset):
        # Arrow unifies the part structs, so image placeholders come back with `text: None`
        assert [p["type"] for p in stored["prompt"][0]["content"]] == [p["type"] for p in original["prompt"][0]["content"]]
        assert len(stored["images"]) == len(original["images"])
        assert all(isinstance(img, Image.Image) for img in stored["images"])
        filled = prepare_multimodal_messages(stored["prompt"], images=stored["images"])
        assert render_gemma3(filled) == render_gemma3(original["prompt"])


def test_image_mask_modalities():
    assert image_mask("a", 4, "text") == [False] * 4
    assert image_mask("a", 4, "image") == [True] * 4
    assert image_mask("a", 0, "mixed", 0.5) == []
    assert image_mask("a", 30, "mixed", 0.0) == [False] * 30
    assert image_mask("a", 30, "mixed", 1.0) == [True] * 30
    # the mask for fewer actions is the prefix of the mask for more
    assert image_mask("a", 30, "mixed", 0.4)[:10] == image_mask("a", 10, "mixed", 0.4)


def test_image_mask_is_near_the_fraction_on_average():
    for fraction in (0.2, 0.5, 0.8):
        shown = [flag for i in range(300) for flag in image_mask(f"row-{i}", 10, "mixed", fraction)]
        assert abs(sum(shown) / len(shown) - fraction) < 0.04


def test_image_mask_is_stable_across_processes():
    code = "from data_gen.prompts import image_mask; print(image_mask('row-42', 40, 'mixed', 0.5))"
    outputs = {
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       env={**os.environ, "PYTHONHASHSEED": seed}).stdout.strip()
        for seed in ("1", "2")
    }
    assert outputs == {str(image_mask("row-42", 40, "mixed", 0.5))}


@pytest.mark.parametrize("domain,before,after", [
    ("chess", "You are a helpful assistant that interprets image-based actions in chess. Here is an image "
              "representing a move: ",
     " In UCI notation, what move does the arrow on the chessboard represent? The move is from the green square to "
     "the red square. (e.g., 'e2e4'). Only output the move and nothing else."),
    ("shell", "You are a helpful assistant that interprets image-based actions in the shell game. Here is an image "
              "representing a swap: ",
     " In shell game notation, which shells are being swapped in the image? Shells are labeled '1', '2', '3' and "
     "the shells being swapped have their numbers highlighted in green. Only output a pair like '1 swap 3' and "
     "nothing else."),
])
def test_perception_prompts(domain, before, after):
    image = action_image(3)
    prompt = build_perception_prompt(domain, image)
    assert prompt == {"prompt": [{"role": "user", "content": [
        {"type": "text", "text": before}, {"type": "image"}, {"type": "text", "text": after}]}], "images": [image]}
    with pytest.raises(ValueError):
        build_perception_prompt(domain, None)


def test_rows_without_images_are_drawn_on_demand():
    from data_gen import render

    row = shell_row(2, images=False)
    prompt = build_prompt(row, "shell", modality="image")
    assert len(prompt["images"]) == 2
    assert prompt["images"][0].tobytes() == render.render_shell_swap(row["actions"][0]).tobytes()


def test_mixed_few_shot_masks_each_turn_by_its_own_row():
    shots = [shell_row(8, example_id=f"train-{i}") for i in range(FEW_SHOT_COUNT)]
    row = shell_row(8, example_id="test-3")
    prompt = build_prompt(row, "shell", style="few-shot", modality="mixed", image_fraction=0.5, few_shot_rows=shots)
    for turn, source in zip(prompt["prompt"][::2], shots + [row]):
        mask = image_mask(source["example_id"], 8, "mixed", 0.5)
        assert [p["type"] for p in turn["content"] if p["type"] == "image"] == ["image"] * sum(mask)
        assert "".join(p["text"] for p in turn["content"] if p["type"] == "text").count(SHELL_CAPTION) == sum(mask)
    expected = [img for source in shots + [row]
                for img, shown in zip(source["image_actions"], image_mask(source["example_id"], 8, "mixed", 0.5))
                if shown]
    assert prompt["images"] == expected
    masks = {tuple(image_mask(s["example_id"], 8, "mixed", 0.5)) for s in shots + [row]}
    assert len(masks) > 1  # the rows do not share one mask


def test_few_shot_prompt_shows_the_examples_answers_but_not_the_rows():
    shots = [shell_row(3, example_id=f"train-{i}", start=1 + i % 3) for i in range(FEW_SHOT_COUNT)]
    row = shell_row(3, example_id="test-9")
    prompt = build_prompt(row, "shell", style="few-shot", few_shot_rows=shots)
    scrambled = dict(row, states=[row["states"][0]] + ["X"] * 3, final_state="X")
    assert build_prompt(scrambled, "shell", style="few-shot", few_shot_rows=shots) == prompt
    assert prompt["prompt"][-1]["role"] == "user"
    expected = (f"{SHELL_INSTRUCTION}\n\n{SHELL_ZERO_SHOT}\nThe initial state is: {row['initial_state']}\n"
                "Here are the moves played:\n" + "".join(f"{a}\n" for a in row["actions"]) + f"\n{SHELL_ZERO_SHOT}")
    assert prompt["prompt"][-1]["content"] == [{"type": "text", "text": expected}]


@pytest.mark.parametrize("domain,instruction,style,question", [
    ("chess", CHESS_INSTRUCTION, "zero-shot", CHESS_ZERO_SHOT), ("chess", CHESS_INSTRUCTION, "few-shot", CHESS_ZERO_SHOT),
    ("chess", CHESS_INSTRUCTION, "chain-of-thought", CHESS_COT), ("chess", CHESS_INSTRUCTION, "fen-trace", CHESS_FEN_TRACE),
    ("chess", CHESS_INSTRUCTION, "cascaded", CHESS_COT), ("shell", SHELL_INSTRUCTION, "zero-shot", SHELL_ZERO_SHOT),
    ("shell", SHELL_INSTRUCTION, "few-shot", SHELL_ZERO_SHOT), ("shell", SHELL_INSTRUCTION, "chain-of-thought", SHELL_COT),
    ("shell", SHELL_INSTRUCTION, "cascaded", SHELL_COT),
])
@pytest.mark.parametrize("modality", ["text", "image", "mixed"])
def test_every_user_turn_has_a_blank_line_after_the_instruction(domain, instruction, style, question, modality):
    make_row = chess_row if domain == "chess" else shell_row
    shots = [make_row(3, example_id=f"train-{i}") for i in range(FEW_SHOT_COUNT)] if style == "few-shot" else None
    prompt = build_prompt(make_row(4), domain, style=style, modality=modality, image_fraction=0.5, few_shot_rows=shots)
    turns = [m for m in prompt["prompt"] if m["role"] == "user"]
    assert len(turns) == (FEW_SHOT_COUNT + 1 if shots else 1)
    for turn in turns:
        first = turn["content"][0]["text"]
        assert first.startswith(f"{instruction}\n\n{question}\nThe initial state is: ")
        assert f"{instruction}\n\n\n" not in first
