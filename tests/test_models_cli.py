import pytest

from models.__main__ import main
from models.tiny import COMPLETE_MARKER


def test_cli_builds_a_folder_and_prints_it(tmp_path, capsys):
    out = tmp_path / "tiny"
    assert main(["tiny", "--family", "gemma3", "--size", "test", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert (out / COMPLETE_MARKER).is_file()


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
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert list(tmp_path.iterdir()) == []
