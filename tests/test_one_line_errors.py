"""Odd input a new user gives the project's commands: each is one `error:` line naming the problem, exit code 2,
before anything is loaded or written."""

import json

import pytest

from evaluation import backends
from evaluation.cli import main as evaluation_main
from evaluation.responses import ResponseFileError, read_records


def _one_error_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    return lines[0]


@pytest.fixture
def no_model(monkeypatch):
    monkeypatch.setattr(backends, "build_backend", lambda config: pytest.fail("the model must not be loaded"))


def test_evaluation_output_that_is_a_file_fails_before_the_model_loads(tmp_path, shell_dataset_dir, capsys, no_model):
    out = tmp_path / "results.txt"
    out.write_text("mine")
    assert evaluation_main(["run", "--model", "m", "--output", str(out), "--data", str(shell_dataset_dir),
                            "--domains", "shell", "--limit", "2"]) == 2
    assert _one_error_line(capsys) == f"error: --output-dir {out} is a file, not a folder: choose a folder for the run"
    assert out.read_text() == "mine"


@pytest.mark.parametrize("index", ['"zero"', "1.5", "true", "-1", "null"])
def test_a_response_record_without_a_whole_number_index_is_refused(tmp_path, shell_dataset_dir, capsys, no_model,
                                                                   index):
    responses = tmp_path / "run" / "responses"
    responses.mkdir(parents=True)
    path = responses / "shell-text.jsonl"
    good = json.dumps({"index": 0, "example_id": "a", "finished": True})
    path.write_text(f'{good}\n{{"index": {index}, "example_id": "b", "finished": true}}\n{good}\n')
    with pytest.raises(ResponseFileError, match="line 2 is not a response record"):
        read_records(path)
    assert evaluation_main(["run", "--model", "m", "--output", str(tmp_path / "run"), "--data",
                            str(shell_dataset_dir), "--domains", "shell", "--modalities", "text", "--resume"]) == 2
    line = _one_error_line(capsys)
    assert "shell-text.jsonl: line 2 is not a response record" in line and "whole-number index" in line


def test_a_missing_model_folder_is_named_as_a_folder(tmp_path, monkeypatch, shell_dataset_dir, capsys):
    from models.errors import ModelNotAvailableError
    from models.loading import load_model_and_processor

    monkeypatch.chdir(tmp_path)
    for name in ("./missing-folder", "runs/sft/missing", str(tmp_path / "absent")):
        with pytest.raises(ModelNotAvailableError, match=f"^model folder {name} does not exist$"):
            load_model_and_processor(name)
    assert evaluation_main(["run", "--model", "./missing-folder", "--output", str(tmp_path / "run"), "--data",
                            str(shell_dataset_dir), "--domains", "shell", "--modalities", "text", "--limit", "2",
                            "--no-progress"]) == 2
    assert _one_error_line(capsys).endswith("model folder ./missing-folder does not exist")


def test_verify_of_a_folder_holding_no_dataset_says_so(tmp_path, capsys):
    from data_gen.cli import main as data_main

    (tmp_path / "notes.txt").write_text("not a dataset")
    assert data_main(["verify", str(tmp_path)]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"error: {tmp_path} holds no dataset: neither a folder written by python -m data_gen")
    assert "official data" not in line and "cannot load official" not in line
