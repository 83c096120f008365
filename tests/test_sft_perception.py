"""The perception warm-up: one action image answered with its action's text, and its validation check."""

import json
from types import SimpleNamespace

import pytest

from data_gen.loader import load_split
from data_gen.prompts import build_perception_prompt
from evaluation.perception import parse_perceived_action
from sft_warmup.config import ScriptArguments
from sft_warmup.dataset import build_perception_dataset, perception_actions
from sft_warmup.early_stop import LOG_FILE, AccuracyStop


@pytest.mark.parametrize("domain", ["chess", "shell"])
def test_perception_examples_ask_about_one_image_and_answer_its_action(domain, request):
    folder = request.getfixturevalue(f"{domain}_dataset_dir")
    rows = load_split(domain, str(folder), "train", images=True)
    data = build_perception_dataset(domain, dataset_path=str(folder), num_actions=3, num_demonstrations=7)
    assert len(data) == 7
    # row by row, the first three actions of each: rows 0 and 1 whole, then row 2's first action
    expected = [(r, p) for r in range(3) for p in range(3)][:7]
    for example, (r, p) in zip(data, expected):
        action = rows[r]["actions"][p]
        assert example["completion"] == [{"role": "assistant", "content": action}]
        assert example["example_id"] == f"{rows[r]['example_id']}:{p}"
        assert parse_perceived_action(domain, example["completion"][0]["content"]) == action
        prompt = build_perception_prompt(domain, rows[r]["image_actions"][p])
        assert [part["type"] for part in example["prompt"][0]["content"]] == ["text", "image", "text"]
        assert example["prompt"][0]["content"][0]["text"] == prompt["prompt"][0]["content"][0]["text"]
        assert len(example["images"]) == 1
        assert example["images"][0].tobytes() == rows[r]["image_actions"][p].tobytes()


def test_perception_actions_keep_natural_frequencies():
    rows = [{"actions": ["1 swap 2", "1 swap 2", "2 swap 3"]}, {"actions": ["1 swap 3"]}]
    assert perception_actions(rows, 2, None) == [(0, 0, "1 swap 2"), (0, 1, "1 swap 2"), (1, 0, "1 swap 3")]
    assert perception_actions(rows, 3, 2) == [(0, 0, "1 swap 2"), (0, 1, "1 swap 2")]


def test_bad_task_is_refused():
    with pytest.raises(ValueError, match="task must be one of tracking, perception"):
        ScriptArguments(dataset_path="data/x", task="reading").validate()


def test_perception_check_scores_each_distinct_validation_image(chess_dataset_dir, tiny_gemma3_dir, tmp_path):
    from models.loading import load_model_and_processor

    model, processor = load_model_and_processor(tiny_gemma3_dir)
    args = ScriptArguments(domain="chess", task="perception", modality="image", dataset_path=str(chess_dataset_dir),
                           num_actions=3, stop_at_accuracy=0.9, stop_check_every=2, stop_check_examples=5,
                           stop_check_max_new_tokens=6)
    stop = AccuracyStop.from_script_args(args, processor, str(chess_dataset_dir), str(tmp_path))
    from accelerate import Accelerator

    stop.bind(SimpleNamespace(accelerator=Accelerator(cpu=True), model_wrapped=model,
                              args=SimpleNamespace(gradient_checkpointing_kwargs=None)))
    rows = load_split("chess", str(chess_dataset_dir), "validation", images=False)
    distinct = list(dict.fromkeys(a for row in rows for a in row["actions"][:3]))[:5]
    assert stop.targets == distinct and len(stop.prompts) == 5
    assert all(len(prompt["images"]) == 1 for prompt in stop.prompts)
    control = SimpleNamespace(should_training_stop=False)
    stop.on_step_end(None, SimpleNamespace(global_step=2, is_world_process_zero=True), control, model=model)
    assert json.loads((tmp_path / LOG_FILE).read_text()) == {"step": 2, "accuracy": 0.0, "count": 5}
    assert control.should_training_stop is False

    stop.measure = lambda model: {"accuracy": 1.0}  # a model that reads every image right
    stop.on_step_end(None, SimpleNamespace(global_step=4, is_world_process_zero=True), control, model=model)
    assert control.should_training_stop is True and stop.stopped_at == 4


def test_encoded_images_are_encoded_once_per_distinct_image():
    from PIL import Image

    from sft_warmup.dataset import EncodedImages

    encode = EncodedImages()
    red, blue = Image.new("RGB", (8, 8), (255, 0, 0)), Image.new("RGB", (8, 8), (0, 0, 255))
    first = encode([red, blue, red.copy()])
    assert first[0]["bytes"] is first[2]["bytes"] and first[0]["bytes"] != first[1]["bytes"]
    assert len(encode._bytes) == 2
    import io

    assert Image.open(io.BytesIO(first[1]["bytes"])).convert("RGB").tobytes() == blue.tobytes()


def test_uniform_actions_are_seeded_and_reach_every_square():
    from data_gen.uniform_actions import uniform_actions

    moves = uniform_actions("chess", 3000, seed=1)
    assert moves == uniform_actions("chess", 3000, seed=1) != uniform_actions("chess", 3000, seed=2)
    assert all(len(m) == 4 and m[:2] != m[2:] for m in moves)
    squares = {f + r for f in "abcdefgh" for r in "12345678"}
    assert {m[:2] for m in moves} == squares and {m[2:] for m in moves} == squares
    assert set(uniform_actions("shell", 60)) == {"1 swap 2", "1 swap 3", "2 swap 3"}
    with pytest.raises(ValueError, match="domain must be chess or shell"):
        uniform_actions("go", 3)


def test_uniform_share_replaces_game_actions_evenly(chess_dataset_dir):
    natural = build_perception_dataset("chess", dataset_path=str(chess_dataset_dir), num_actions=3,
                                       num_demonstrations=8)
    mixed = build_perception_dataset("chess", dataset_path=str(chess_dataset_dir), num_actions=3,
                                     num_demonstrations=8, uniform_fraction=0.5, seed=3)
    assert len(mixed) == 8
    uniform = [e["example_id"].startswith("uniform:") for e in mixed]
    assert uniform == [False, True] * 4
    # the game examples are the first four of the natural ones, in order
    assert [e["action"] for e, u in zip(mixed, uniform) if not u] == [e["action"] for e in natural][:4]
    all_uniform = build_perception_dataset("chess", dataset_path=str(chess_dataset_dir), num_demonstrations=5,
                                           uniform_fraction=1.0, seed=3)
    assert all(e["example_id"].startswith("uniform:") for e in all_uniform)
    for example in mixed:
        assert example["completion"] == [{"role": "assistant", "content": example["action"]}]


@pytest.mark.parametrize("images, image_size", [("lazy", 112), ("lazy", 64), ("embed", 112), ("embed", 64)])
def test_a_drawn_action_looks_exactly_like_the_same_action_in_the_data(images, image_size, tmp_path):
    from data_gen.generate import generate_dataset
    from data_gen.loader import ActionDrawer

    folder = tmp_path / "chess"
    generate_dataset("chess", folder, train=3, validation=1, test=1, num_actions=3, seed=0, images=images,
                     image_size=112, num_proc=1)
    row = load_split("chess", str(folder), "train", images=True, image_size=image_size)[0]
    draw = ActionDrawer("chess", folder, image_size)
    for action, image in zip(row["actions"], row["image_actions"]):
        drawn = draw(action)
        assert drawn.size == image.size == (image_size, image_size)
        assert drawn.convert("RGB").tobytes() == image.convert("RGB").tobytes()


def test_uniform_perception_refuses_official_data_and_bad_shares(chess_dataset_dir):
    from data_gen.errors import DataGenError
    from data_gen.loader import ActionDrawer

    with pytest.raises(DataGenError, match="only folders written by python -m data_gen"):
        ActionDrawer("chess", None)
    with pytest.raises(ValueError, match=r"uniform_fraction must be in \[0, 1\]"):
        build_perception_dataset("chess", dataset_path=str(chess_dataset_dir), uniform_fraction=1.5)
    with pytest.raises(ValueError, match="fewer than the 150 game demonstrations asked"):  # 40 rows x 3 actions
        build_perception_dataset("chess", dataset_path=str(chess_dataset_dir), num_actions=3,
                                 num_demonstrations=300, uniform_fraction=0.5)
    with pytest.raises(ValueError, match=r"perception_uniform_fraction must be in \[0, 1\]"):
        ScriptArguments(dataset_path="data/x", task="perception", perception_uniform_fraction=-0.1).validate()
    with pytest.raises(ValueError, match="applies to the perception task only"):
        ScriptArguments(dataset_path="data/x", perception_uniform_fraction=0.5).validate()


def test_perception_summary_tells_the_from_square_from_the_to_square():
    from evaluation.perception import perception_summary

    def item(action, perceived):
        return {"action": action, "perceived": perceived, "correct": perceived == action}

    records = [{"perception": [item("e2e4", "e2e4"), item("d7d6", "d7d5")]},
               {"perception": [item("g1f3", None), item("b8c6", "c8c6")]}]
    summary = perception_summary(records)
    assert summary["perception_count"] == 4
    assert summary["perception_accuracy"] == 0.25
    assert summary["perception_from_square_accuracy"] == 0.5    # e2e4, d7d6; the unreadable answer misses both
    assert summary["perception_to_square_accuracy"] == 0.5      # e2e4, b8c6
    shell = perception_summary([{"perception": [item("1 swap 2", "1 swap 2")]}])
    assert shell["perception_accuracy"] == 1.0 and "perception_from_square_accuracy" not in shell
