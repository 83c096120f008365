import pytest

from data_gen.prompts import build_prompt
from rewards.parsing import parse_chess_answer, parse_shell_answer
from sft_warmup.dataset import build_sft_examples
from sft_warmup.demonstrations import DEFAULT_DEMO_STYLE, DemonstrationError, make_demonstration
from tests.test_prompts import chess_row, shell_row


def test_shell_track_format():
    row = {"example_id": "s", "initial_state": 2, "actions": ["1 swap 2", "2 swap 3"], "states": [2, 1, 1],
           "final_state": 1}
    assert make_demonstration(row, "shell", "track") == (
        "Start: ball under shell 2\nMove 1: ball under shell 1\nMove 2: ball under shell 1\nFINAL ANSWER: 1")
    assert make_demonstration(row, "shell", "transcribe-then-track") == (
        "Start: ball under shell 2\nMove 1: 1 swap 2, ball under shell 1\nMove 2: 2 swap 3, ball under shell 1\n"
        "FINAL ANSWER: 1")
    assert make_demonstration(row, "shell", "final-only") == "FINAL ANSWER: 1"


def test_chess_formats():
    row = chess_row(2, images=False)
    final = "rnbqkbnr/pppp1ppp/8/4p3/4P3/8/PPPP1PPP/RNBQKBNR w KQkq - 0 2"
    assert row["final_state"] == final
    after_1 = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR"
    assert make_demonstration(row, "chess", "track") == (
        f"BOARD_AFTER_MOVE_1: {after_1}\nBOARD_AFTER_MOVE_2: {final.split()[0]}\nFINAL ANSWER: {final}")
    assert make_demonstration(row, "chess", "transcribe-then-track") == (
        f"MOVE_1: e2e4, BOARD_AFTER_MOVE_1: {after_1}\nMOVE_2: e7e5, BOARD_AFTER_MOVE_2: {final.split()[0]}\n"
        f"FINAL ANSWER: {final}")
    assert make_demonstration(row, "chess", "final-only") == f"FINAL ANSWER: {final}"


@pytest.mark.parametrize("style", ["track", "transcribe-then-track", "final-only"])
def test_demonstrations_parse_back_to_the_target(style):
    for length in (0, 1, 10):
        chess = chess_row(length, images=False)
        assert parse_chess_answer(make_demonstration(chess, "chess", style)) == chess["final_state"]
        shell = shell_row(length, images=False)
        assert parse_shell_answer(make_demonstration(shell, "shell", style)) == shell["final_state"]


def test_wrong_states_fail_the_reward_check():
    row = shell_row(3, images=False)
    wrong = dict(row, states=row["states"][:-1] + [4], final_state=4)  # no shell 4: the reward gives 0
    with pytest.raises(DemonstrationError):
        make_demonstration(wrong, "shell", "track")
    chess = chess_row(2, images=False)
    broken = dict(chess, states=chess["states"][:-1] + ["not a fen"], final_state="not a fen")
    with pytest.raises(DemonstrationError, match="scores 0.0"):
        make_demonstration(broken, "chess", "track")


@pytest.mark.parametrize("row,message", [
    (dict(shell_row(3, images=False), states=[2, 1]), "states"),
    (dict(shell_row(3, images=False), final_state=3 if shell_row(3)["final_state"] != 3 else 1), "truncate"),
])
def test_inconsistent_rows_are_refused(row, message):
    with pytest.raises(DemonstrationError, match=message):
        make_demonstration(row, "shell", "track")


def test_bad_style_domain_and_mask():
    row = shell_row(2, images=False)
    with pytest.raises(DemonstrationError, match="demonstration style"):
        make_demonstration(row, "shell", "steps")
    with pytest.raises(DemonstrationError, match="domain"):
        make_demonstration(row, "minecraft", "track")
    with pytest.raises(DemonstrationError, match="mask"):
        make_demonstration(row, "shell", "track", mask=[True])


@pytest.mark.parametrize("domain,make_row", [("chess", chess_row), ("shell", shell_row)])
@pytest.mark.parametrize("modality", ["text", "image", "mixed"])
def test_sft_examples_are_prompt_completion_rows(domain, make_row, modality):
    rows = [make_row(12, example_id=f"{domain}-{i}") for i in range(3)]
    if domain == "shell":
        for i, row in enumerate(rows):  # three distinct trajectories
            rows[i] = make_row(12, example_id="x" * (i + 1), start=1 + i)
    dataset = build_sft_examples(rows, domain, num_actions=10, num_demonstrations=None if domain == "shell" else 1,
                                 modality=modality, image_fraction=0.5)
    assert set(dataset.column_names) >= {"prompt", "completion", "images"}
    for example, row in zip(dataset, rows):
        short = dict(row, actions=row["actions"][:10], image_actions=row["image_actions"][:10],
                     states=row["states"][:11], final_state=row["states"][10])
        expected = build_prompt(short, domain, modality=modality, image_fraction=0.5)
        assert [m["role"] for m in example["prompt"]] == ["user"]
        texts = [p["text"] for p in example["prompt"][0]["content"] if p["type"] == "text"]
        assert texts == [p["text"] for p in expected["prompt"][0]["content"] if p["type"] == "text"]
        assert len(example["images"]) == len(expected["images"])
        assert example["completion"] == [
            {"role": "assistant", "content": make_demonstration(short, domain, DEFAULT_DEMO_STYLE)}]
        assert example["final_state"] == row["states"][10]


def test_sft_examples_skip_repeated_prefixes_and_check_the_count():
    rows = [shell_row(10, example_id="same") for _ in range(3)]
    assert len(build_sft_examples(rows, "shell", num_actions=10, num_demonstrations=None)) == 1
    with pytest.raises(ValueError, match="fewer than the 2"):
        build_sft_examples(rows, "shell", num_actions=10, num_demonstrations=2)


@pytest.mark.parametrize("style", ["track", "transcribe-then-track", "final-only"])
@pytest.mark.parametrize("domain,make_row", [("chess", chess_row), ("shell", shell_row)])
@pytest.mark.parametrize("modality", ["text", "image", "mixed"])
def test_every_style_domain_and_modality_scores_exactly_one(style, domain, make_row, modality):
    from rewards import REWARDS
    from sft_warmup.demonstrations import REWARD_FOR_DOMAIN

    rows = [make_row(6, example_id=f"{domain}-{modality}")]
    dataset = build_sft_examples(rows, domain, num_actions=6, num_demonstrations=1, demo_style=style,
                                 modality=modality, image_fraction=0.5)
    example = dataset[0]
    assert len(example["images"]) == {"text": 0, "image": 6}.get(modality, len(example["images"]))
    reward = REWARDS[REWARD_FOR_DOMAIN[domain]]
    score = reward([example["completion"]], final_state=[example["final_state"]],
                   initial_state=[example["initial_state"]])
    assert score == [1.0]


def test_a_row_that_cannot_score_one_stops_the_dataset():
    good = shell_row(4, example_id="good", images=False)
    bad = dict(shell_row(4, example_id="bad", start=1, images=False))
    bad["states"] = bad["states"][:-1] + [5]
    bad["final_state"] = 5
    with pytest.raises(DemonstrationError, match="'bad'"):
        build_sft_examples([good, bad], "shell", num_actions=4, num_demonstrations=None, modality="text")


def test_shell_update_formats():
    row = {"example_id": "s", "initial_state": 2, "actions": ["1 swap 2", "2 swap 3"], "states": [2, 1, 1],
           "final_state": 1}
    assert make_demonstration(row, "shell", "update") == (
        "Start: ball under shell 2\n1 swap 2: ball 2 -> 1\n2 swap 3: ball 1 -> 1\nFINAL ANSWER: 1")
    assert make_demonstration(row, "shell", "numbered-update") == (
        "Start: ball under shell 2\nMove 1: image 1: green shells are 1 and 2, so 1 swap 2 with ball 2 -> 1\n"
        "Move 2: image 2: green shells are 2 and 3, so 2 swap 3 with ball 1 -> 1\nFINAL ANSWER: 1")
    for length in (0, 1, 10):
        shell = shell_row(length, images=False)
        for style in ("update", "numbered-update"):
            assert parse_shell_answer(make_demonstration(shell, "shell", style)) == shell["final_state"]
    with pytest.raises(DemonstrationError, match="'numbered-update' is for shell only"):
        make_demonstration(chess_row(2, images=False), "chess", "numbered-update")


def test_an_update_step_is_as_many_tiny_tokens_as_the_prompt_line_of_its_swap(tiny_gemma3_dir):
    from transformers import AutoProcessor

    tokenizer = AutoProcessor.from_pretrained(tiny_gemma3_dir).tokenizer
    row = shell_row(10, images=False)
    answer = make_demonstration(row, "shell", "update")
    prompt = build_prompt(row, "shell")["prompt"][0]["content"][0]["text"]
    listed = prompt.split("Here are the moves played:\n", 1)[1].split("\n\n", 1)[0]
    steps = answer.split("\n", 1)[1].rsplit("\nFINAL ANSWER", 1)[0] + "\n"
    step_ids = tokenizer(steps, add_special_tokens=False)["input_ids"]
    assert len(step_ids) == len(tokenizer(listed + "\n", add_special_tokens=False)["input_ids"]) == 40
    # the swap's second shell and the old position share a token; the new position (and newline) is the next
    first = [tokenizer.decode([i]) for i in step_ids[:4]]
    assert first == [row["actions"][0][0], " swap ", f"{row['actions'][0][-1]}: ball {row['states'][0]}",
                     f" -> {row['states'][1]}\n"]
    numbered = make_demonstration(row, "shell", "numbered-update").splitlines()[1] + "\n"
    ids = tokenizer(numbered, add_special_tokens=False)["input_ids"]
    x, y = row["actions"][0].split(" swap ")
    # eleven tokens, as many as an image action of the prompt at 4 image tokens: the step's number, its image's,
    # the two green shells read from it, the swap with the old position, then the new position
    assert [tokenizer.decode([i]) for i in ids] == [
        "Move 1: ", "image 1: ", "green ", "shells ", "are ", x, " and ", y, ", so ",
        f"{row['actions'][0]} with ball {row['states'][0]}", f" -> {row['states'][1]}\n"]


def _chess_game(moves, start=None):
    import chess

    board = chess.Board(start) if start else chess.Board()
    states = [board.fen()]
    for move in moves:
        board.push_uci(move)
        states.append(board.fen())
    return {"example_id": "c", "initial_state": states[0], "actions": list(moves), "states": states,
            "final_state": states[-1]}


def test_chess_update_restates_each_changed_rank_before_writing_it():
    game = _chess_game(["e2e4", "d7d5", "e4d5", "g8f6", "g1f3", "f6d5", "f1c4", "c7c6", "e1g1"])
    assert make_demonstration(game, "chess", "update").splitlines() == [
        "e2e4 P: 2 PPPPPPPP -> PPPP1PPP, 4 8 -> 4P3",
        "d7d5 p: 7 pppppppp -> ppp1pppp, 5 8 -> 3p4",
        "e4d5 P: 4 4P3 -> 8, 5 3p4 -> 3P4",
        "g8f6 n: 8 rnbqkbnr -> rnbqkb1r, 6 8 -> 5n2",
        "g1f3 N: 1 RNBQKBNR -> RNBQKB1R, 3 8 -> 5N2",
        "f6d5 n: 6 5n2 -> 8, 5 3P4 -> 3n4",  # a capture: the captured piece is overwritten
        "f1c4 B: 1 RNBQKB1R -> RNBQK2R, 4 8 -> 2B5",
        "c7c6 p: 7 ppp1pppp -> pp2pppp, 6 8 -> 2p5",
        "e1g1 K: 1 RNBQK2R -> RNBQ1RK1",  # castling: king and rook on one rank
        f"FINAL ANSWER: {game['final_state']}",
    ]
    en_passant = _chess_game(["e5d6"], "rnbqkbnr/ppp1pppp/8/3pP3/8/8/PPPP1PPP/RNBQKBNR w KQkq d6 0 3")
    assert make_demonstration(en_passant, "chess", "update").splitlines()[0] == "e5d6 P: 5 3pP3 -> 8, 6 8 -> 3P4"
    promotion = _chess_game(["b7a8q"], "rn2kbnr/pP3ppp/8/8/8/8/PPPP1PPP/RNBQKBNR w KQkq - 0 7")
    assert make_demonstration(promotion, "chess", "update").splitlines()[0] == (
        "b7a8q P: 7 pP3ppp -> p4ppp, 8 rn2kbnr -> Qn2kbnr")
    for length in (0, 1, 10):
        row = chess_row(length, images=False)
        assert parse_chess_answer(make_demonstration(row, "chess", "update")) == row["final_state"]


@pytest.mark.parametrize("style, image_tokens", [("numbered-update", 4), ("numbered-update-brief", 1),
                                                 ("numbered-update-restated", 16)])
def test_a_numbered_step_is_as_many_tokens_as_an_image_action_of_its_geometry(style, image_tokens, tiny_gemma3_dir):
    from transformers import AutoProcessor, Gemma3Processor

    loaded = AutoProcessor.from_pretrained(tiny_gemma3_dir)
    processor = Gemma3Processor(loaded.image_processor, loaded.tokenizer, chat_template=loaded.chat_template,
                                image_seq_length=image_tokens)
    row = shell_row(10, images=True)
    prompt = build_prompt(row, "shell", modality="image")
    text = processor.apply_chat_template(prompt["prompt"], tokenize=False, add_generation_prompt=True)
    ids = processor(text=text, images=prompt["images"])["input_ids"][0]
    starts = [i for i, token in enumerate(ids) if token == processor.tokenizer.boi_token_id]
    image_action = {b - a for a, b in zip(starts, starts[1:])}
    steps = make_demonstration(row, "shell", style).splitlines()[1:-1]
    step_lengths = {len(processor.tokenizer(step + "\n", add_special_tokens=False)["input_ids"]) for step in steps}
    assert len(starts) == 10 and len(steps) == 10
    assert image_action == step_lengths == {7 + image_tokens}
