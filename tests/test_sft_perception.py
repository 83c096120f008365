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
