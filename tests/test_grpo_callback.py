"""The cross-modal callback measures what it says: each modality's own prompts, scored against the final state,
with a policy whose answers are right on text and wrong on images; and a new run never reuses an old run's rows."""

import json
import re
from types import SimpleNamespace

import pytest

from grpo.callbacks import CrossModalEvalCallback
from grpo.config import ScriptArguments
from grpo.data import build_eval_source


def text_reading_policy(model, processor, prompts, **kwargs):
    """A stub policy: it reads the prompt's text, tracks every swap written there and answers; the swaps shown as
    images it cannot see, so on image prompts it answers the initial shell."""
    answers = []
    for prompt in prompts:
        text = "".join(part.get("text", "") for message in prompt["prompt"] for part in message["content"])
        ball = int(re.search(r"The initial state is: (\d)", text).group(1))
        for x, y in re.findall(r"^(\d) swap (\d)$", text, flags=re.MULTILINE):
            ball = {int(x): int(y), int(y): int(x)}.get(ball, ball)
        answers.append(f"Tracking the ball.\nFINAL ANSWER: {ball}")
    return answers


@pytest.fixture
def callback(shell_dataset_dir, tmp_path, monkeypatch):
    import inference.validation

    monkeypatch.setattr(inference.validation, "generate_responses", text_reading_policy)
    script_args = ScriptArguments(dataset_path=str(shell_dataset_dir), num_actions=3, eval_num_examples=10,
                                  eval_modalities=["text", "image"], image_size=112)
    source = build_eval_source(script_args)
    return CrossModalEvalCallback(source, None, domain="shell", settings=[("text", None), ("image", None)],
                                  every_steps=1, max_new_tokens=8, batch_size=4, output_dir=str(tmp_path))


def test_each_modality_is_decoded_from_its_own_prompts_and_scored_against_the_final_state(callback):
    rows = callback.source.rows
    unchanged = sum(row["initial_state"] == row["final_state"] for row in rows) / len(rows)
    assert 0 < unchanged < 1  # the two answers differ on some rows, so each bug below changes a number
    figures = dict(callback.measure(None, [("text", None), ("image", None)]))
    assert figures[("text", None)]["accuracy"] == 1.0  # read off the text: right everywhere
    # the image prompts hide the swaps: right only where the ball ends where it started
    assert figures[("image", None)]["accuracy"] == pytest.approx(unchanged)
    assert figures[("image", None)]["count"] == figures[("text", None)]["count"] == len(rows) == 10


def _state(step):
    return SimpleNamespace(global_step=step, is_world_process_zero=True, max_steps=10)


def test_a_new_run_never_reuses_an_old_runs_rows(callback, tmp_path):
    old = {"step": 0, "domain": "shell", "modality": "text", "accuracy": 0.9, "count": 10}
    (tmp_path / "cross_modal_eval.jsonl").write_text(json.dumps(old) + "\n")
    callback.eval_on_start = False
    callback.on_train_begin(None, _state(0), None)
    assert callback._pending(0) == callback.settings  # step 0 is evaluated again, for this run
    assert (tmp_path / "cross_modal_eval.jsonl").read_text() == ""


def test_a_resumed_run_keeps_the_rows_up_to_its_checkpoint(callback, tmp_path):
    rows = [{"step": s, "domain": "shell", "modality": m, "count": 10} for s in (0, 2) for m in ("text", "image")]
    (tmp_path / "cross_modal_eval.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
    callback.eval_on_start = False
    callback.on_train_begin(None, _state(2), None)
    assert callback._pending(2) == [] and callback._pending(0) == [] and callback._pending(4) == callback.settings


def test_a_corrupt_log_is_refused_not_rewritten(callback, tmp_path):
    """The same policy as the evaluation's response files: a cut last line is a crash and goes, a corrupt line
    anywhere else stops the run with a line naming it, and the file is left as it is."""
    from common.files import CorruptFileError
    from grpo.report import read_eval_lines

    path = tmp_path / "cross_modal_eval.jsonl"
    row = json.dumps({"step": 0, "domain": "shell", "modality": "text", "count": 10})
    path.write_text(f'{row}\n{{"step": 1, "dom\n{row}\n')
    callback.eval_on_start = False
    with pytest.raises(CorruptFileError, match="cross_modal_eval.jsonl: line 2 is not valid JSON"):
        callback.on_train_begin(None, _state(2), None)
    with pytest.raises(CorruptFileError, match="line 2"):
        read_eval_lines(str(path))
    assert path.read_text() == f'{row}\n{{"step": 1, "dom\n{row}\n'
    path.write_text(f'{row}\n{{"step": 1, "dom')  # cut short by a kill: the complete lines are read
    assert [line["step"] for line in read_eval_lines(str(path))] == [0]
