"""The warm-up's length curriculum and its accuracy-based stop."""

import json
from types import SimpleNamespace

import pytest

from data_gen.loader import load_split
from rewards import REWARDS
from sft_warmup.config import ScriptArguments
from sft_warmup.dataset import build_sft_examples, curriculum_length
from sft_warmup.early_stop import LOG_FILE, AccuracyStop


def test_curriculum_lengths_are_fixed_by_the_id_and_cover_the_range():
    lengths = [curriculum_length(f"row-{i}", 2, 6) for i in range(400)]
    assert lengths == [curriculum_length(f"row-{i}", 2, 6) for i in range(400)]
    assert set(lengths) == {2, 3, 4, 5, 6}
    assert curriculum_length("x", 4, 4) == 4


def test_curriculum_demonstrations_end_at_their_own_length_and_score_one(shell_dataset_dir):
    rows = load_split("shell", str(shell_dataset_dir), "train", images=False)
    data = build_sft_examples(rows, "shell", num_actions=10, num_demonstrations=30, min_num_actions=1)
    lengths = set()
    for example in data:
        answer = example["completion"][0]["content"]
        moves = [line for line in answer.splitlines() if line.startswith("Move ")]
        lengths.add(len(moves))
        prompt = example["prompt"][0]["content"][0]["text"]
        listed = prompt.split("Here are the moves played:\n", 1)[1].split("\n\n", 1)[0].splitlines()
        assert len(listed) == len(moves)
        assert REWARDS["shell_binary"]([answer], final_state=[example["final_state"]]) == [1.0]
    assert len(lengths) > 3 and max(lengths) <= 10


@pytest.mark.parametrize("field, value, message", [
    ("min_num_actions", 0, "min_num_actions"), ("min_num_actions", 11, "min_num_actions"),
    ("stop_at_accuracy", 1.5, "stop_at_accuracy"), ("stop_check_every", 0, "stop_check_every"),
    ("stop_after_checks", 0, "stop_after_checks"), ("stop_check_dense_every", 0, "stop_check_dense_every"),
    ("stop_check_dense_from", 0.5, "stop_check_dense_from"),  # without stop_at_accuracy: nothing to be near
    ("stop_check_from", -5, "stop_check_from"),
])
def test_bad_curriculum_or_stop_settings_name_the_field(field, value, message):
    args = ScriptArguments(dataset_path="data/x", num_actions=10, **{field: value})
    with pytest.raises(ValueError, match=message):
        args.validate()


def _stop(shell_dataset_dir, tmp_path, threshold, processor=None, model=None, after=1, **dense):
    """The stop callback bound to a one-process trainer holding `model`."""
    from accelerate import Accelerator

    args = ScriptArguments(dataset_path=str(shell_dataset_dir), num_actions=10, stop_at_accuracy=threshold,
                           stop_check_every=5, stop_check_examples=4, stop_check_max_new_tokens=8,
                           stop_after_checks=after, **dense)
    args.validate()
    stop = AccuracyStop.from_script_args(args, processor, str(shell_dataset_dir), str(tmp_path))
    trainer = SimpleNamespace(accelerator=Accelerator(cpu=True), model_wrapped=model,
                              args=SimpleNamespace(gradient_checkpointing_kwargs=None))
    return stop.bind(trainer)


def _scripted(stop: AccuracyStop, scores) -> AccuracyStop:
    """The callback with its checks' accuracies read from `scores` instead of decoded."""
    scores = iter(scores)

    class Scripted(AccuracyStop):
        def measure(self, model):
            return {"accuracy": next(scores)}

    stop.__class__ = Scripted
    return stop


def _checked_steps(tmp_path) -> list[int]:
    return [json.loads(line)["step"] for line in (tmp_path / LOG_FILE).read_text().splitlines()]


def test_stop_check_decodes_validation_prompts_and_keeps_training_below_the_threshold(
        shell_dataset_dir, tiny_gemma3_dir, tmp_path):
    from models.loading import load_model_and_processor

    model, processor = load_model_and_processor(tiny_gemma3_dir)
    stop = _stop(shell_dataset_dir, tmp_path, 0.5, processor, model)
    from data_gen.schema import select_prefixes

    expected = select_prefixes(load_split("shell", str(shell_dataset_dir), "validation", images=False), 10, 4)
    assert stop.targets == [(row["final_state"], row["initial_state"]) for row in expected]
    assert len(stop.prompts) == 4
    control = SimpleNamespace(should_training_stop=False)
    state = SimpleNamespace(global_step=5, is_world_process_zero=True)
    stop.on_step_end(None, state, control, model=model)
    line = json.loads((tmp_path / LOG_FILE).read_text())
    assert stop.actions == [list(row["actions"]) for row in expected]
    # a random model answers nothing parseable and restates no action
    assert line == {"step": 5, "accuracy": 0.0, "transcribed_actions": None, "transcribed_by_position": [0.0] * 10,
                    "count": 4}
    assert control.should_training_stop is False and stop.stopped_at is None
    state.global_step = 6  # not a check step: nothing decoded, nothing logged
    stop.on_step_end(None, state, control, model=model)
    assert len((tmp_path / LOG_FILE).read_text().splitlines()) == 1


def test_a_balanced_stop_check_takes_the_openings_in_turn(shell_dataset_dir, tmp_path):
    from data_gen.schema import select_prefixes

    rows = select_prefixes(load_split("shell", str(shell_dataset_dir), "validation", images=False), 10, None)
    openings = [(row["initial_state"], row["actions"][0]) for row in rows]
    firsts = list(dict.fromkeys(openings))  # in the order the split first shows them
    count = len(firsts) + 1
    again = next(opening for opening in firsts if openings.count(opening) > 1)
    assert openings[:count] != firsts + [again]  # in split order, another opening comes twice first

    def checked(**balanced):
        args = ScriptArguments(dataset_path=str(shell_dataset_dir), num_actions=10, stop_at_accuracy=0.5,
                               stop_check_examples=count, **balanced)
        args.validate()
        stop = AccuracyStop.from_script_args(args, None, str(shell_dataset_dir), str(tmp_path))
        return [(initial, actions[0]) for (_, initial), actions in zip(stop.targets, stop.actions)]

    # every opening once, then the first that has a second row
    assert checked(stop_check_balanced=True) == firsts + [again]
    assert checked() == openings[:count]


def test_reaching_the_threshold_stops_training(shell_dataset_dir, tiny_gemma3_dir, tmp_path):
    from transformers import AutoModelForImageTextToText

    class Measured(AccuracyStop):
        def measure(self, model):
            return {"accuracy": 0.75}

    stop = _stop(shell_dataset_dir, tmp_path, 0.7, model=AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir))
    stop.__class__ = Measured
    control = SimpleNamespace(should_training_stop=False)
    stop.on_step_end(None, SimpleNamespace(global_step=10, is_world_process_zero=True), control, model=None)
    assert control.should_training_stop is True and stop.stopped_at == 10


def test_the_stop_waits_for_consecutive_checks_counted_across_a_resume(shell_dataset_dir, tiny_gemma3_dir, tmp_path):
    from transformers import AutoModelForImageTextToText

    scores = iter([0.8, 0.6, 0.8, 0.9])

    class Measured(AccuracyStop):
        def measure(self, model):
            return {"accuracy": next(scores)}

    model = AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir)
    stop = _stop(shell_dataset_dir, tmp_path, 0.7, model=model, after=2)
    stop.__class__ = Measured
    stopped = []
    for step in (5, 10, 15):
        control = SimpleNamespace(should_training_stop=False)
        stop.on_step_end(None, SimpleNamespace(global_step=step, is_world_process_zero=True), control, model=None)
        stopped.append(control.should_training_stop)
    assert stopped == [False, False, False]  # 0.8 alone, then broken by 0.6, then one in a row again
    resumed = _stop(shell_dataset_dir, tmp_path, 0.7, model=model, after=2)  # a new callback on the same log
    resumed.__class__ = Measured
    control = SimpleNamespace(should_training_stop=False)
    resumed.on_step_end(None, SimpleNamespace(global_step=20, is_world_process_zero=True), control, model=None)
    assert control.should_training_stop is True and resumed.stopped_at == 20


def test_chess_checks_log_changed_squares_and_can_stop_on_them(chess_dataset_dir, tiny_gemma3_dir, tmp_path):
    from accelerate import Accelerator

    from models.loading import load_model_and_processor

    args = ScriptArguments(domain="chess", dataset_path=str(chess_dataset_dir), num_actions=3, stop_at_accuracy=0.7,
                           stop_metric="changed_square_accuracy", stop_check_every=1, stop_check_examples=4,
                           stop_check_max_new_tokens=8)
    args.validate()
    stop = AccuracyStop.from_script_args(args, None, str(chess_dataset_dir), str(tmp_path))
    model, _ = load_model_and_processor(tiny_gemma3_dir)
    stop.bind(SimpleNamespace(accelerator=Accelerator(cpu=True), model_wrapped=model,
                              args=SimpleNamespace(gradient_checkpointing_kwargs=None)))
    for step, metrics in ((1, {"accuracy": 0.95, "changed_square_accuracy": 0.5}),
                          (2, {"accuracy": 0.9, "changed_square_accuracy": 0.75})):
        stop.measure = lambda model, metrics=metrics: metrics
        control = SimpleNamespace(should_training_stop=False)
        stop.on_step_end(None, SimpleNamespace(global_step=step, is_world_process_zero=True), control)
        assert control.should_training_stop is (step == 2)  # per-square 0.95 does not stop it: changed squares do
    lines = [json.loads(line) for line in (tmp_path / LOG_FILE).read_text().splitlines()]
    assert lines[1] == {"step": 2, "accuracy": 0.9, "changed_square_accuracy": 0.75, "count": 4}


def test_a_mixed_warm_up_can_check_on_image_prompts_alone(chess_dataset_dir, tmp_path):
    common = dict(domain="chess", dataset_path=str(chess_dataset_dir), num_actions=3, stop_at_accuracy=0.9,
                  stop_check_examples=6, modality="mixed", image_fraction=0.5, mix_per="trajectory")
    shown = {}
    for check in (None, "image", "text"):
        args = ScriptArguments(**common, stop_check_modality=check)
        args.validate()
        stop = AccuracyStop.from_script_args(args, None, str(chess_dataset_dir), str(tmp_path))
        shown[check] = [len(prompt["images"]) for prompt in stop.prompts]  # image actions in each check prompt
    assert shown["image"] == [3] * 6 and shown["text"] == [0] * 6
    assert set(shown[None]) == {0, 3}  # unset: the warm-up's own mix of whole-image and whole-text trajectories
    with pytest.raises(ValueError, match="stop_check_modality"):
        ScriptArguments(**common, stop_check_modality="mixed").validate()


@pytest.mark.parametrize("kwargs", [{"stop_metric": "exact"}, {"stop_metric": "changed_square_accuracy"},
                                    {"domain": "chess", "task": "perception", "stop_metric": "changed_square_accuracy"}])
def test_stop_metric_must_exist_for_the_task(kwargs):
    with pytest.raises(ValueError, match="stop_metric"):
        ScriptArguments(dataset_path="data/x", **kwargs).validate()


def test_checks_come_more_often_near_the_threshold_and_go_on_so_after_a_resume(
        shell_dataset_dir, tiny_gemma3_dir, tmp_path):
    from transformers import AutoModelForImageTextToText

    model = AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir)
    dense = {"stop_check_dense_from": 0.5, "stop_check_dense_every": 2}
    scores = iter([0.3, 0.6, 0.4, 0.6, 0.7, 0.9])

    def run(stop, steps):
        for step in steps:
            control = SimpleNamespace(should_training_stop=False)
            stop.on_step_end(None, SimpleNamespace(global_step=step, is_world_process_zero=True), control, model=None)
            if control.should_training_stop:
                return step

    stop = _scripted(_stop(shell_dataset_dir, tmp_path, 0.8, model=model, **dense), scores)
    assert run(stop, range(1, 16)) is None
    assert _checked_steps(tmp_path) == [5, 10, 12, 15]  # 0.6 at step 10: every 2 steps; 0.4 at 12: every 5 again
    resumed = _scripted(_stop(shell_dataset_dir, tmp_path, 0.8, model=model, **dense), scores)  # last check: 0.6
    assert run(resumed, range(16, 40)) == 18  # checks at 16 (0.7) and 18 (0.9)
    assert _checked_steps(tmp_path) == [5, 10, 12, 15, 16, 18]


def test_without_a_dense_setting_the_checks_keep_their_cadence(shell_dataset_dir, tiny_gemma3_dir, tmp_path):
    from transformers import AutoModelForImageTextToText

    model = AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir)
    stop = _scripted(_stop(shell_dataset_dir, tmp_path, 0.8, model=model), [0.75] * 4)
    for step in range(1, 21):
        stop.on_step_end(None, SimpleNamespace(global_step=step, is_world_process_zero=True),
                         SimpleNamespace(should_training_stop=False), model=None)
    assert _checked_steps(tmp_path) == [5, 10, 15, 20]


def test_no_check_before_stop_check_from_and_the_cadence_after_it_is_kept(shell_dataset_dir, tiny_gemma3_dir,
                                                                          tmp_path):
    from transformers import AutoModelForImageTextToText

    model = AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir)
    stop = _scripted(_stop(shell_dataset_dir, tmp_path, 0.8, model=model, stop_check_from=12), [0.75] * 3)
    for step in range(1, 26):
        stop.on_step_end(None, SimpleNamespace(global_step=step, is_world_process_zero=True),
                         SimpleNamespace(should_training_stop=False), model=None)
    assert _checked_steps(tmp_path) == [15, 20, 25]
