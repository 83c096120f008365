"""Resuming only from complete checkpoints."""

import pytest

from training.checkpoints import remove_incomplete_checkpoints, resolve_resume
from training.args import ConfigError


def _checkpoint(root, step, complete=True):
    folder = root / f"checkpoint-{step}"
    folder.mkdir()
    (folder / "model.safetensors").write_bytes(b"x")
    if complete:
        (folder / "trainer_state.json").write_text("{}")
    return folder


def test_true_picks_the_newest_complete_checkpoint(tmp_path):
    _checkpoint(tmp_path, 2)
    newest_complete = _checkpoint(tmp_path, 10)
    _checkpoint(tmp_path, 12, complete=False)
    assert resolve_resume(True, str(tmp_path)) == str(newest_complete)
    assert resolve_resume("true", str(tmp_path)) == str(newest_complete)


def test_nothing_to_resume(tmp_path):
    assert resolve_resume(None, str(tmp_path)) is None
    assert resolve_resume("false", str(tmp_path)) is None
    assert resolve_resume(True, str(tmp_path / "absent")) is None


def test_explicit_path_must_be_complete(tmp_path):
    broken = _checkpoint(tmp_path, 4, complete=False)
    with pytest.raises(ConfigError, match="resume_from_checkpoint"):
        resolve_resume(str(broken), str(tmp_path))


def test_incomplete_checkpoints_are_removed(tmp_path):
    kept = _checkpoint(tmp_path, 2)
    broken = _checkpoint(tmp_path, 4, complete=False)
    assert remove_incomplete_checkpoints(str(tmp_path)) == [str(broken)]
    assert kept.exists() and not broken.exists()
