import subprocess
import sys

import pytest

from models.__main__ import main
from models.tiny import COMPLETE_MARKER, FAMILIES


def test_cli_builds_a_folder_and_prints_it(tmp_path, capsys):
    out = tmp_path / "tiny"
    assert main(["tiny", "--family", "gemma3", "--size", "test", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert (out / COMPLETE_MARKER).is_file()


@pytest.mark.parametrize("family", FAMILIES)
def test_cli_takes_every_family(family, tiny_model_factory, capsys):
    folder = tiny_model_factory(family)  # built by the same build_tiny_model the command calls
    assert main(["tiny", "--family", family, "--out", str(folder)]) == 0
    assert capsys.readouterr().out.strip() == str(folder)
    other = next(f for f in FAMILIES if f != family)
    assert main(["tiny", "--family", other, "--out", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "already holds" in err[0]


def test_module_entry_point_exits_2_with_one_error_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "models", "tiny", "--family", "llama", "--out", str(tmp_path / "m")],
                            capture_output=True, text=True)
    assert result.returncode == 2 and result.stdout == ""
    err = result.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: argument --family: invalid choice: 'llama'")
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["tiny", "--family", "llama", "--out", "x"],
        ["tiny", "--size", "huge", "--out", "x"],
        ["tiny"],
        ["build"],
    ],
)
def test_bad_input_is_one_error_line_and_exit_2(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert list(tmp_path.iterdir()) == []
