"""report.md in the paper's table layout with published numbers beside ours, and the PNG plots (no model)."""

import PIL.Image
import pytest

from evaluation.plots import write_plots
from evaluation.report import render_report
from evaluation.settings import expand_settings

CHESS_METRICS = ("exact_match", "exact_board_match", "changed_square_accuracy", "legal_board_rate")


def _entry(value, half=0.05, metrics=("accuracy",)):
    entry = {"invalid_count": 0, "count": 500}
    for metric in metrics:
        entry.update({metric: value, f"{metric}_ci_lower": value - half, f"{metric}_ci_upper": value + half})
    return entry


def _run(model, modalities=("text", "image"), styles=("chain-of-thought", "cascaded"), lengths=(10,), fractions=()):
    settings = expand_settings(["chess", "shell"], list(modalities), list(fractions), list(styles), list(lengths))
    summary = {"baselines": {}}
    for number, (key, s) in enumerate(settings.items()):
        value = 0.2 + 0.6 * number / len(settings)
        metrics = ("accuracy",) + (CHESS_METRICS if s.domain == "chess" else ())
        summary[key] = _entry(value, metrics=metrics)
        if s.cascaded:
            summary[key].update(_entry(0.9, 0.02, ("perception_accuracy",)))
        summary["baselines"][key] = ({"game_start": _entry(0.75, 0.005, ("accuracy",) + CHESS_METRICS)}
                                     if s.domain == "chess" else {"random": {"accuracy": 1 / 3}})
    config = {"model": model, "label": None, "backend": "openai", "data": None, "split": "test", "limit": 500,
              "settings": {key: s.to_dict() for key, s in settings.items()}}
    return config, summary


def _section(report, title):
    lines = report.splitlines()
    start = next(i for i, line in enumerate(lines) if title in line)
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("#")), len(lines))
    return lines[start:end]


def _row(section, name):
    return [cell.strip() for cell in next(line for line in section if line.startswith(f"| {name} |")).split("|")[2:-1]]


def test_published_numbers_sit_under_ours_in_each_table():
    config, summary = _run("gpt-4o-2024-08-06")
    report = render_report(config, summary)
    chess = _section(report, "Table 6.4 layout")
    ours = chess.index(next(line for line in chess if line.startswith("| gpt-4o-2024-08-06 |")))
    assert chess[ours + 1].startswith("| GPT-4o (published) |")
    assert _row(chess, "GPT-4o (published)") == ["94.2 ± 0.3", "83.4 ± 0.4"]
    assert _row(chess, "Game start (published)") == ["74.9 ± 0.5", "74.9 ± 0.5"]
    assert _row(chess, "Game start") == ["75.0 ± 0.5", "75.0 ± 0.5"]

    strong = _section(report, "Table 6.5 layout")
    assert _row(strong, "GPT-4o (published)") == ["7.8 ± 2.4", "87.0 ± 0.7", "85.0 ± 3.1",
                                                  "2.0 ± 1.3", "61.4 ± 1.1", "82.4 ± 3.3"]
    assert _row(strong, "Game start (published)")[2] == "100.0 ± 0.0"

    shell = _section(report, "Table 6.6 layout")
    assert _row(shell, "Random") == ["33.3", "33.3"]
    assert _row(shell, "GPT-4o (published)") == ["98.2 ± 1.2", "36.6 ± 4.2"]

    cascaded = _section(report, "Chess: perception and cascaded inference (Table 6.7 layout)")
    assert _row(cascaded, "GPT-4o (published)") == ["92.9 ± 0.7", "94.2 ± 0.3", "83.4 ± 0.4", "92.8 ± 0.3", "+9.4"]
    ours = _row(cascaded, "gpt-4o-2024-08-06")
    assert ours[0] == "90.0 ± 2.0" and ours[-1].startswith(("+", "-"))


def test_no_published_row_without_the_same_model_and_setting():
    report = render_report(*_run("runs/grpo-shell-checkpoint"))
    assert "(published)" not in report.replace("Game start (published)", "").replace("Random (published)", "")
    report = render_report(*_run("google/gemma-3-4b-it", lengths=(5, 20)))
    assert "(published)" not in report and "## 5 actions" in report and "## 20 actions" in report
    # Gemma 3 4B IT has per-square numbers only (Table 6.9): no row of dashes in the Table 6.5 layout
    report = render_report(*_run("google/gemma-3-4b-it"))
    assert _row(_section(report, "Table 6.4 layout"), "Gemma 3 4B IT (published)") == ["45.4 ± 0.6", "35.9 ± 0.5"]
    assert not any("Gemma 3 4B IT (published)" in line for line in _section(report, "Table 6.5 layout"))


def test_one_action_reads_singular():
    report = render_report(*_run("m", lengths=(1, 2)))
    assert "## 1 action\n" in report and "## 2 actions\n" in report


def test_plots_against_actions_and_image_fraction(tmp_path):
    config, summary = _run("my-model", modalities=("text", "image", "mixed"), lengths=(1, 2, 5),
                           fractions=(0.25, 0.5))
    written = write_plots(tmp_path, config, summary)
    names = sorted(path.name for path in written)
    kinds = ("actions", "image_fraction")
    assert names == sorted(f"{d}_accuracy_vs_{x}.png" for d in ("chess", "shell") for x in kinds)
    for path in written:
        with PIL.Image.open(path) as image:
            assert image.format == "PNG" and image.size[0] > image.size[1] > 300


@pytest.mark.parametrize("modalities", [("text", "image"), ("text", "mixed")])
def test_no_plot_without_a_sweep(tmp_path, modalities):
    config, summary = _run("my-model", modalities=modalities, styles=("chain-of-thought",))
    written = write_plots(tmp_path, config, summary)
    # one length: no curve against the number of actions; text + image without mixed: no fraction sweep
    expected = [f"{d}_accuracy_vs_image_fraction.png" for d in ("chess", "shell")] if "mixed" in modalities else []
    assert [path.name for path in written] == expected
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(path.name for path in written)


def test_degenerate_summaries_render_and_plot(tmp_path):
    """One chess example: no interval for the clustered metrics; no changed square: no changed-square metric."""
    from rewards.scoring import aggregate, score_example

    start = "rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR w KQkq - 0 1"
    config, summary = _run("tiny", modalities=("text", "image"), styles=("chain-of-thought",), lengths=(1, 2))
    one = aggregate("chess", [score_example("chess", f"FINAL ANSWER: {start}", start, start)])
    assert one["accuracy"] == 1.0 and one["accuracy_pm"] is None and one["changed_square_accuracy"] is None
    for key, setting in config["settings"].items():
        if setting["domain"] == "chess":
            summary[key] = one
            summary["baselines"][key] = {"game_start": aggregate("chess", [])}
        else:
            summary[key] = aggregate("shell", [])
    report = render_report(config, summary)
    strong = _section(report, "Table 6.5 layout")
    assert _row(strong, "tiny")[:3] == ["100.0 ± 39.7", "-", "100.0 ± 39.7"]  # Wilson of 1/1; no changed square
    assert _row(_section(report, "Table 6.4 layout"), "tiny") == ["100.0", "100.0"]  # one board: no interval
    assert _row(_section(report, "Table 6.4 layout"), "Game start") == ["-", "-"]     # no example: no value
    assert _row(_section(report, "Table 6.6 layout"), "tiny") == ["0.0 ± 0.0", "0.0 ± 0.0"]  # Wilson (0, 0)
    written = write_plots(tmp_path, config, summary)
    assert written and all(path.stat().st_size > 1000 for path in written)
