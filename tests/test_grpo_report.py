"""Cross-modal table/plot and the evaluation log reader."""

import json

from grpo.report import cross_modal_table, read_eval_lines, write_cross_modal_report


def _line(step, modality, accuracy, **extra):
    return {"step": step, "domain": "shell", "modality": modality, "accuracy": accuracy,
            "accuracy_ci_lower": accuracy - 0.05, "accuracy_ci_upper": accuracy + 0.05,
            "invalid_count": 0, "count": 20, **extra}


def test_table_has_base_and_trained_rows_with_intervals():
    lines = [_line(0, "text", 0.4), _line(0, "image", 0.3), _line(10, "text", 0.9), _line(10, "image", 0.35)]
    table = cross_modal_table(lines, "shell", trained_modality="text")
    assert "| MODEL | TEXT | IMAGE |" in table
    assert "| BASE (step 0) | 40.0 ± 5.0 | 30.0 ± 5.0 |" in table
    assert "| + GRPO TEXT (step 10) | 90.0 ± 5.0 | 35.0 ± 5.0 |" in table


def test_mixed_column_and_missing_cells():
    lines = [_line(0, "text", 0.5), _line(4, "text", 0.6), _line(4, "mixed", 0.2, image_fraction=0.5)]
    table = cross_modal_table(lines, "shell", trained_modality="mixed")
    assert "| MODEL | TEXT | MIXED0.5 |" in table
    assert "| BASE (step 0) | 50.0 ± 5.0 | n/a |" in table


def test_lopsided_interval_is_written_out():
    line = {**_line(0, "text", 0.0), "accuracy_ci_lower": 0.0, "accuracy_ci_upper": 0.658}
    assert "| BASE (step 0) | 0.0 [0.0, 65.8] |" in cross_modal_table([line], "shell")


def test_reader_drops_a_torn_last_line_and_report_writes_files(tmp_path):
    path = tmp_path / "cross_modal_eval.jsonl"
    path.write_text(json.dumps(_line(0, "text", 0.5)) + "\n" + json.dumps(_line(2, "text", 0.7)) + "\n{\"step\": 4, \"dom")
    assert [line["step"] for line in read_eval_lines(str(path))] == [0, 2]
    written = write_cross_modal_report(str(tmp_path), "shell", trained_modality="text")
    assert (tmp_path / "cross_modal_table.md").read_text().count("step") >= 2
    assert (tmp_path / "cross_modal_eval.png").stat().st_size > 1000
    assert len(written) == 2


def test_report_without_lines_writes_nothing(tmp_path):
    assert write_cross_modal_report(str(tmp_path), "chess") == []
    assert not (tmp_path / "cross_modal_table.md").exists()


def test_eval_lines_carry_where_they_were_measured_and_every_chess_metric():
    import chess

    from grpo.callbacks import eval_line
    from rewards.scoring import aggregate, score_example

    board = chess.Board()
    start = board.fen()
    board.push_uci("e2e4")
    target = board.fen()
    per_example = [score_example("chess", f"FINAL ANSWER: {target}", target, initial_state=start),
                   score_example("chess", "no answer", target, initial_state=start)]
    figures = aggregate("chess", per_example)
    line = eval_line(6, "chess", "mixed", 0.5, figures)
    assert (line["step"], line["domain"], line["modality"], line["image_fraction"]) == (6, "chess", "mixed", 0.5)
    for key in ("accuracy", "accuracy_ci_lower", "accuracy_ci_upper", "invalid_count", "count", "exact_match",
                "exact_board_match", "changed_square_accuracy", "legal_board_rate",
                "exact_match_ci_lower", "legal_board_rate_ci_upper"):
        assert key in line, key
    assert (line["count"], line["invalid_count"], line["exact_match"]) == (2, 1, 0.5)
    assert json.loads(json.dumps(line)) == line
    text = eval_line(0, "shell", "text", None, aggregate("shell", [score_example("shell", "FINAL ANSWER: 2", 2)]))
    assert "image_fraction" not in text and text["accuracy"] == 1.0


def test_lines_without_an_interval_or_a_value(tmp_path):
    one = {**_line(0, "text", 1.0), "accuracy_ci_lower": None, "accuracy_ci_upper": None, "count": 1}
    empty = {**_line(0, "image", 0.0), "accuracy": None, "accuracy_ci_lower": None, "accuracy_ci_upper": None}
    assert "| BASE (step 0) | 100.0 | n/a |" in cross_modal_table([one, empty], "shell")
    path = tmp_path / "cross_modal_eval.jsonl"
    path.write_text(json.dumps(one) + "\n" + json.dumps({**one, "step": 2}) + "\n" + json.dumps(empty) + "\n")
    write_cross_modal_report(str(tmp_path), "shell")
    assert (tmp_path / "cross_modal_eval.png").stat().st_size > 1000
