import os
import subprocess
import sys

import pytest

from data_gen.cli import main

ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}


def _run(*args, env=None):
    return subprocess.run([sys.executable, "-m", "data_gen", *args], capture_output=True, text=True,
                          env=env or ENV, timeout=120)


def test_generate_prints_a_summary_then_verify_passes(tmp_path, capsys):
    out = tmp_path / "shell"
    code = main(["--domain", "shell", "--out", str(out), "--train", "20", "--validation", "5", "--test", "30",
                 "--num-actions", "6", "--images", "embed", "--image-size", "96"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "rows: train 20, validation 5, test 30" in captured.out
    assert "test baseline random: 33.3%" in captured.out and "content hash:" in captured.out
    check = _run("verify", str(out))  # the one run through `python -m data_gen` itself
    assert check.returncode == 0, check.stderr
    assert "test: 30 rows ok" in check.stdout


@pytest.mark.parametrize("args, message", [
    (["--domain", "go"], "unknown domain 'go'"),
    (["--domain", "shell", "--num-actions", "0"], "--num-actions must be between 1 and 100"),
    (["--domain", "shell", "--num-actions", "ten"], "invalid int value"),
    (["--domain", "shell", "--images", "png"], "--images must be one of"),
    (["--domain", "shell", "--train", "-3"], "--train must be a whole number"),
    (["--domain", "shell", "--num-actions", "1"], "only 9 exist"),
    (["--domain", "chess", "--pgn", "missing.pgn"], "PGN file not found"),
    (["--domain", "chess", "--start-ply", "soon"], "expected 'random' or a whole number"),
    (["--domain", "shell", "--bogus"], "unrecognized arguments: --bogus"),
    (["--domain", "shell", "--image-size", "8"], "--image-size must be between"),
])
def test_bad_input_is_one_error_line_exit_2_and_nothing_written(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        raise SystemExit(main([*args, "--out", str(tmp_path / "out")]))
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], captured.err
    assert captured.out == "" and list(tmp_path.iterdir()) == []


def test_verify_of_a_missing_folder_is_one_error_line(tmp_path, capsys):
    assert main(["verify", str(tmp_path / "nothing")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"error: dataset folder not found: {tmp_path / 'nothing'}"]


def test_verify_reports_prefixes_shared_between_train_and_test(tmp_path, capsys):
    out = tmp_path / "shell"
    assert main(["--domain", "shell", "--out", str(out), "--train", "30", "--validation", "3", "--test", "12",
                 "--num-actions", "4"]) == 0
    capsys.readouterr()
    # whole trajectories are disjoint across splits, and 4 actions is all a row has
    assert main(["verify", str(out), "--no-images"]) == 0
    assert "train/test overlap: no 10-action prefix shared" in capsys.readouterr().out
    # one-swap prefixes (27 of them) cannot all differ between 30 train and 12 test rows
    assert main(["verify", str(out), "--no-images", "--num-actions", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: ") and "share their 1-action prefix with a train row" in err[-1]
    from data_gen.loader import load_split
    from data_gen.schema import prefix_fingerprint

    train, test = (load_split("shell", str(out), split=s, images=False) for s in ("train", "test"))
    words = err[0].split()
    test_row, train_row, fingerprint = int(words[2]), int(words[7]), words[-1]
    assert fingerprint == prefix_fingerprint(test[test_row]["initial_state"], test[test_row]["actions"][:1])
    assert fingerprint == prefix_fingerprint(train[train_row]["initial_state"], train[train_row]["actions"][:1])
