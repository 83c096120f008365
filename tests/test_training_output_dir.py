"""The output-folder policy of both training entry points: resume when asked, start again when asked, else refuse."""

import json

import pytest

from common.files import CorruptFileError
from training.args import ConfigError
from training.output_dir import plan_output_dir, trim_step_log

STEP_LOGS = {"cross_modal_eval.jsonl": True, "samples.jsonl": False}


def _run_folder(root, steps=(1, 2), incomplete=()):
    """A run folder as a killed run leaves it: provenance, step logs, checkpoints."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "run_info.json").write_text("{}")
    for step in (*steps, *incomplete):
        folder = root / f"checkpoint-{step}"
        folder.mkdir()
        (folder / "model.safetensors").write_bytes(b"x")
        if step in steps:
            (folder / "trainer_state.json").write_text(json.dumps({"global_step": step}))
    lines = [{"step": s, "modality": m} for s in range(4) for m in ("text", "image")]
    (root / "cross_modal_eval.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    (root / "samples.jsonl").write_text("".join(json.dumps({"step": s}) + "\n" for s in range(4)) + '{"step": 4, "co')
    return root


def _steps(path):
    return [json.loads(line)["step"] for line in path.read_text().splitlines()]


@pytest.mark.parametrize("resume", [None, False, "false"])
def test_a_folder_holding_anything_is_refused_unless_asked(tmp_path, resume):
    run = _run_folder(tmp_path / "run")
    before = sorted(p.name for p in run.iterdir())
    with pytest.raises(ConfigError, match="^output_dir: .* is not empty .*--resume_from_checkpoint true.*"
                                          "--overwrite_output_dir true"):
        plan_output_dir(str(run), resume, overwrite=False)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="is not empty"):
        plan_output_dir(str(other), resume, overwrite=False)
    assert sorted(p.name for p in run.iterdir()) == before


def test_an_absent_or_empty_folder_starts_a_new_run(tmp_path):
    (tmp_path / "empty").mkdir()
    for folder in (tmp_path / "absent", tmp_path / "empty"):
        plan = plan_output_dir(str(folder), None, overwrite=False)
        assert (plan.resume, plan.clear) == (None, False)
    assert plan_output_dir(str(tmp_path / "absent"), "true", overwrite=False).resume is None


def test_overwrite_removes_the_old_run_and_nothing_else(tmp_path):
    run = _run_folder(tmp_path / "run")
    plan = plan_output_dir(str(run), None, overwrite=True)
    assert plan.clear and plan.resume is None
    assert plan.apply(STEP_LOGS) is None
    assert run.is_dir() and list(run.iterdir()) == []  # no old checkpoint, step-0 row or sample survives
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="^overwrite_output_dir: .* holds files but no run"):
        plan_output_dir(str(other), None, overwrite=True)
    with pytest.raises(ConfigError, match="not both"):
        plan_output_dir(str(run), "true", overwrite=True)


def test_resume_continues_from_the_newest_complete_checkpoint_and_trims_the_step_logs(tmp_path):
    run = _run_folder(tmp_path / "run", steps=(1, 2), incomplete=(3,))
    plan = plan_output_dir(str(run), "true", overwrite=False)
    assert plan.apply(STEP_LOGS) == str(run / "checkpoint-2")
    assert not (run / "checkpoint-3").exists()  # cut short by the kill
    # rows of step 2 were written before checkpoint-2 was saved; samples of step 2 after it (step 3's generation)
    assert _steps(run / "cross_modal_eval.jsonl") == [0, 0, 1, 1, 2, 2]
    assert _steps(run / "samples.jsonl") == [0, 1]


def test_resume_from_an_older_checkpoint_of_the_run_is_refused(tmp_path):
    run = _run_folder(tmp_path / "run", steps=(1, 2))
    with pytest.raises(ConfigError, match="^resume_from_checkpoint: .* holds checkpoint-2, newer than checkpoint-1"):
        plan_output_dir(str(run), str(run / "checkpoint-1"), overwrite=False)


def test_resume_before_the_first_checkpoint_starts_the_run_again(tmp_path):
    run = _run_folder(tmp_path / "run", steps=(), incomplete=(1,))
    plan = plan_output_dir(str(run), "true", overwrite=False)
    assert plan.clear and plan.apply(STEP_LOGS) is None and list(run.iterdir()) == []
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="holds neither a checkpoint nor a run"):
        plan_output_dir(str(other), "true", overwrite=False)


def test_a_step_log_corrupt_before_its_last_line_is_refused(tmp_path):
    path = tmp_path / "cross_modal_eval.jsonl"
    path.write_text('{"step": 0}\n{"step": 1, "acc\n{"step": 2}\n')
    with pytest.raises(CorruptFileError, match="line 2 is not valid JSON"):
        trim_step_log(str(path), 1, True)
    assert path.read_text() == '{"step": 0}\n{"step": 1, "acc\n{"step": 2}\n'
