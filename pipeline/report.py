"""A setting's folder: summary.json, report.md (the paper's Table 6.9 layout), training curves and samples.

Shell Game is scored right or wrong (accuracy, McNemar's exact test of GRPO against its warm-up); chess by
per-square accuracy with the stronger metrics beside it (changed squares, exact board, legal board, invalid
answers) and the game-start baseline of the same test rows, GRPO against its warm-up by a Wilcoxon signed-rank
test on the per-example per-square and changed-square scores.
"""

from __future__ import annotations

import json
from pathlib import Path

from common.machine import probe_line
from pipeline.config import setting_key, warmup_is_mixed
from pipeline.stages import Paths, describe, example_scores, game_start_baseline, sample_responses, trainer_log
from pipeline.stats import (
    board_transitions, mcnemar_exact, paired_mean_test, paired_outcomes, paired_scores, paired_wilcoxon, rank_lean)
from pipeline.targets import setting_checks, targets_section
from rewards.invalid_boards import invalid_causes
from rewards.transcription import actions_restated_right, transcription_rate

DOMAIN_NAMES = {"shell": "Shell Game", "chess": "Chess"}
ACTION_WORDS = {"shell": "swaps", "chess": "moves"}
EVAL_NAMES = ("base", "sft", "grpo")
STAGE_WORDS = {"base": "base", "sft": "warm-up", "grpo": "GRPO"}
STAGE_LABELS = {"base": "Tiny Gemma 3 (base, random weights)", "sft": "+ SFT warm-up {m}", "grpo": "+ GRPO {m}"}
# Table 6.9 of the paper, 10 actions, chain-of-thought (percent, 95% half-width); chess is per-square accuracy.
PAPER_ROWS = {
    "shell": (
        ("Gemma 3 4B IT (base)", (37.6, 4.2), (32.8, 4.1)),
        ("+ GRPO text", (92.2, 2.4), (27.4, 3.9)),
        ("+ GRPO image", (39.4, 4.3), (90.4, 2.6)),
        ("GPT-4o-mini", (66.2, 4.1), (33.8, 4.1)),
        ("Gemma 3 27B IT", (56.8, 4.3), (30.4, 4.0)),
    ),
    "chess": (
        ("Gemma 3 4B IT (base)", (45.4, 0.6), (35.9, 0.5)),
        ("+ GRPO text", (97.1, 0.2), (73.3, 0.5)),
        ("+ GRPO image", (67.9, 0.5), (92.5, 0.3)),
        ("GPT-4o-mini", (67.0, 0.5), (41.8, 0.5)),
        ("Gemma 3 27B IT", (53.7, 0.6), (48.6, 0.6)),
    ),
}
# The chess metrics reported at every stage: (summary key, column title, kind); rates and ratios in [0, 1].
CHESS_METRICS = (
    ("accuracy", "per square", "ratio"),
    ("changed_square_accuracy", "changed squares", "ratio"),
    ("exact_board_match", "exact board", "ratio"),
    ("exact_match", "exact FEN", "ratio"),
    ("legal_board_rate", "legal board", "ratio"),
    ("invalid_count", "invalid", "count"),
)


def _half(entry: dict, key: str) -> float:
    return (entry[f"{key}_ci_upper"] - entry[f"{key}_ci_lower"]) / 2


def metric_cell(entry: dict | None, key: str = "accuracy") -> str:
    """`84.8 ± 3.1` (percent, 95% half-width); without an interval (too few examples) the value alone, and `-`
    where there is no value (no example, or no board with a changed square)."""
    if not entry or entry.get(key) is None:
        return "-"
    if key == "invalid_count":
        return f"{entry[key]}/{entry['count']}"
    if entry.get(f"{key}_ci_lower") is None or entry.get(f"{key}_ci_upper") is None:
        return f"{100 * entry[key]:.1f}"
    return f"{100 * entry[key]:.1f} ± {100 * _half(entry, key):.1f}"


def _paper_cell(value: tuple[float, float]) -> str:
    return f"{value[0]:.1f} ± {value[1]:.1f}"


def stage_label(stage: str, trained: str) -> str:
    return STAGE_LABELS[stage].format(m=trained)


def results_table(summaries: dict, domain: str, trained: str, modalities: list[str]) -> str:
    """Table 6.9's layout for one domain: our stages, then the paper's rows (chess: per-square accuracy)."""
    columns = ["text", "image"]
    name = DOMAIN_NAMES[domain]
    lines = ["| Model | Text | Image |", "|---|---|---|", f"| **{name}, this run** | | |"]
    for stage in EVAL_NAMES:
        cells = [metric_cell(summaries[stage].get(f"{domain}-{m}")) if m in modalities else "-" for m in columns]
        lines.append(f"| {stage_label(stage, trained)} | {' | '.join(cells)} |")
    if domain == "chess":
        start = summaries["base"].get("game_start_baseline")
        if start:
            lines.append(f"| Game start (predict the initial board) | {metric_cell(start)} | {metric_cell(start)} |")
    lines.append(f"| **{name}, paper (Table 6.9)** | | |")
    for label, text, image in PAPER_ROWS[domain]:
        lines.append(f"| {label} | {_paper_cell(text)} | {_paper_cell(image)} |")
    return "\n".join(lines)


def trained_sentence(config: dict) -> str:
    """Which actions each stage trained on, and what is held out of what."""
    trained, seed = config["trained_modality"], config["seed"]
    if warmup_is_mixed(config):
        share = config["sft"].get("image_fraction")
        share = f" ({share:.0%} image)" if isinstance(share, (int, float)) else ""
        return (f"GRPO trains on **{trained}** actions only; the tracking warm-up before it learned from text and "
                f"image trajectories{share}, so the other modality is held out of GRPO, not of the "
                f"warm-up (seed {seed}).")
    return f"The model is trained on **{trained}** actions only; the other modality is held out (seed {seed})."


def chess_metrics_table(summaries: dict, trained: str, modalities: list[str]) -> str:
    """Every chess metric per stage and modality, with the game-start baseline of the same rows."""
    header = "| Stage | Actions | " + " | ".join(title for _, title, _ in CHESS_METRICS) + " |"
    lines = [header, "|" + "---|" * (len(CHESS_METRICS) + 2)]
    for stage in EVAL_NAMES:
        for modality in modalities:
            entry = summaries[stage].get(f"chess-{modality}")
            mark = " (trained)" if modality == trained else " (held out)"
            cells = [metric_cell(entry, key) for key, _, _ in CHESS_METRICS]
            lines.append(f"| {stage_label(stage, trained)} | {modality}{mark} | {' | '.join(cells)} |")
    start = summaries["base"].get("game_start_baseline")
    if start:
        cells = [metric_cell(start, key) for key, _, _ in CHESS_METRICS]
        lines.append(f"| Game start | both | {' | '.join(cells)} |")
    return "\n".join(lines)


def _figure(path: Path, title: str, xlabel: str, ylabel: str, series: dict[str, tuple[list, list]],
            ylim=None) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = {name: xy for name, xy in series.items() if xy[0]}
    if not series:
        return None
    fig, ax = plt.subplots(figsize=(5.5, 3.4), dpi=150)
    for name, (xs, ys) in series.items():
        ax.plot(xs, ys, marker="o" if len(xs) < 30 else None, markersize=3, linewidth=1.4, label=name)
    ax.set(title=title, xlabel=xlabel, ylabel=ylabel)
    if ylim:
        ax.set_ylim(*ylim)
    ax.grid(alpha=0.3)
    if len(series) > 1:
        ax.legend(frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _curve(log: list[dict], key: str) -> tuple[list, list]:
    points = [(entry["step"], entry[key]) for entry in log if key in entry and "step" in entry]
    return [p[0] for p in points], [p[1] for p in points]


def interval_errors(entry: dict, key: str) -> tuple[float, float]:
    """Error-bar lengths below and above the value (0 where there is no interval)."""
    # max(0, ...): the bounds of 0% or 100% can miss the point by a rounding error
    lower, upper = entry.get(f"{key}_ci_lower"), entry.get(f"{key}_ci_upper")
    return (0.0 if lower is None else max(0.0, 100 * (entry[key] - lower)),
            0.0 if upper is None else max(0.0, 100 * (upper - entry[key])))


def _bars(ax, summaries: dict, domain: str, trained: str, modalities: list[str], key: str) -> None:
    width = 0.8 / len(modalities)
    for k, modality in enumerate(modalities):
        xs, ys, errors = [], [], [[], []]
        for i, stage in enumerate(EVAL_NAMES):
            entry = summaries[stage].get(f"{domain}-{modality}")
            if not entry or entry.get(key) is None:
                continue
            xs.append(i + (k - (len(modalities) - 1) / 2) * width)
            ys.append(100 * entry[key])
            low, high = interval_errors(entry, key)
            errors[0].append(low)
            errors[1].append(high)
        label = f"{modality} ({'trained' if modality == trained else 'held out'})"
        bars = ax.bar(xs, ys, width, yerr=errors, capsize=3, label=label)
        ax.bar_label(bars, fmt="%.1f", fontsize=7, padding=2)
    ax.set_xticks(range(len(EVAL_NAMES)), ["base", "SFT warm-up", "GRPO"])


def accuracy_figure(path: Path, summaries: dict, domain: str, trained: str, modalities: list[str]) -> Path:
    """Grouped bars per stage and modality with 95% intervals, the trained modality marked (chess: per-square
    and changed-square accuracy side by side, with the game-start baseline)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("accuracy", "accuracy (%)")] if domain == "shell" else [
        ("accuracy", "per-square accuracy (%)"), ("changed_square_accuracy", "changed-square accuracy (%)")]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.4), dpi=150, squeeze=False)
    for ax, (key, ylabel) in zip(axes[0], panels):
        _bars(ax, summaries, domain, trained, modalities, key)
        if domain == "shell":
            ax.axhline(100 / 3, color="grey", linestyle=":", linewidth=1, label="random shell")
        elif key == "accuracy" and (summaries["base"].get("game_start_baseline") or {}).get("accuracy") is not None:
            start = 100 * summaries["base"]["game_start_baseline"]["accuracy"]
            ax.axhline(start, color="grey", linestyle=":", linewidth=1, label=f"game start ({start:.1f})")
        ax.set(ylabel=ylabel, ylim=(0, 109))
        ax.legend(frameon=False, fontsize=7, loc="upper left")
    fig.suptitle(f"{DOMAIN_NAMES[domain]}, trained on {trained}, test split (95% intervals)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def warmup_checks(run_dir: Path) -> list[dict]:
    from grpo.report import read_eval_lines
    from sft_warmup.early_stop import LOG_FILE

    return read_eval_lines(str(run_dir / LOG_FILE))


def _warmup_stop_line(name: str, checks: list[dict], threshold: float | None) -> str:
    if not checks:
        return ""
    last = checks[-1]
    how = "stopped" if threshold is not None and last["accuracy"] >= threshold else \
        "ran to the end without reaching its stop accuracy; last check"
    return (f"The {name} {how} at step {last['step']}: {100 * last['accuracy']:.0f}% greedy accuracy on "
            f"{last['count']} validation examples.")


def _moving_average(xy: tuple[list, list], window: int = 10) -> tuple[list, list]:
    """Trailing mean over `window` points: a step's reward comes from only a few prompts."""
    xs, ys = xy
    return xs, [sum(ys[max(0, i - window + 1):i + 1]) / (i + 1 - max(0, i - window + 1)) for i in range(len(ys))]


def write_curves(paths: Paths, checks: list[dict], perception_checks: list[dict] | None = None) -> list[Path]:
    """The training curves; the perception warm-up's only when `perception_checks` is given (the recipe has one)."""
    from grpo.report import EVAL_LOG_NAME, read_eval_lines

    sft_log, grpo_log = trainer_log(paths.sft), trainer_log(paths.grpo)
    written = []
    if perception_checks is not None:
        written += [
            _figure(paths.root / "perception_loss.png", "Perception warm-up", "step", "training loss",
                    {"loss": _curve(trainer_log(paths.perception), "loss")}),
            _figure(paths.root / "perception_validation_accuracy.png",
                    "Perception warm-up: greedy validation accuracy (one action image)", "step", "accuracy",
                    {"accuracy": ([c["step"] for c in perception_checks], [c["accuracy"] for c in perception_checks])},
                    ylim=(-0.02, 1.02)),
        ]
    written += [
        _figure(paths.root / "sft_loss.png", "SFT warm-up", "step", "training loss", {"loss": _curve(sft_log, "loss")}),
        _figure(paths.root / "sft_validation_accuracy.png", "SFT warm-up: greedy validation accuracy", "step",
                "accuracy", {"accuracy": ([c["step"] for c in checks], [c["accuracy"] for c in checks])},
                ylim=(-0.02, 1.02)),
        _figure(paths.root / "grpo_reward.png", "GRPO", "step", "fraction",
                {"mean reward (10-step mean)": _moving_average(_curve(grpo_log, "reward")),
                 "groups with zero reward spread (10-step mean)":
                     _moving_average(_curve(grpo_log, "frac_reward_zero_std"))}, ylim=(-0.02, 1.02)),
    ]
    lines = read_eval_lines(str(paths.grpo / EVAL_LOG_NAME)) if (paths.grpo / EVAL_LOG_NAME).exists() else []
    by_modality: dict[str, tuple[list, list]] = {}
    for line in sorted(lines, key=lambda item: item["step"]):
        xs, ys = by_modality.setdefault(line["modality"], ([], []))
        xs.append(line["step"])
        ys.append(line["accuracy"])
    written.append(_figure(paths.root / "cross_modal_accuracy.png", "Cross-modal callback (validation)", "GRPO step",
                           "accuracy", by_modality, ylim=(-0.02, 1.02)))
    return [path for path in written if path]


def _verdict(sample: dict, domain: str) -> str:
    if domain == "shell":
        return "correct" if sample["correct"] else "wrong"
    scores = sample["scores"]
    changed = f"{scores.get('changed_correct', 0)}/{scores.get('changed_total', 0)} changed squares"
    return f"{100 * scores.get('accuracy', 0.0):.1f}% of squares, {changed}"


def write_samples(paths: Paths, domain: str, modalities: list[str], count: int, trained: str) -> Path:
    parts = ["# Sample completions (greedy, test split)", ""]
    for stage in EVAL_NAMES:
        for modality in modalities:
            parts.append(f"## {stage}, {modality} actions")
            for sample in sample_responses(paths, stage, f"{domain}-{modality}", count):
                parts += [f"`{sample['example_id']}`: start {sample['initial_state']}, moves "
                          f"{', '.join(sample['actions'] or [])}; target {sample['target']} "
                          f"({_verdict(sample, domain)})", "",
                          "```", sample["response"].strip() or "(empty)", "```", ""]
    parts += _fixed_by_grpo(paths, domain, trained, count)
    path = paths.root / "samples.md"
    path.write_text("\n".join(parts))
    return path


def _gain(before: dict, after: dict, domain: str) -> float:
    if domain == "shell":
        return float(after["correct"]) - float(before["correct"])
    return after["scores"].get("changed_correct", 0) - before["scores"].get("changed_correct", 0)


def _fixed_by_grpo(paths: Paths, domain: str, trained: str, count: int) -> list[str]:
    """The examples GRPO improved most over the warm-up (shell: wrong before, right after), side by side."""
    key = f"{domain}-{trained}"
    before = {s["example_id"]: s for s in sample_responses(paths, "sft", key, None)}
    improved = [(s, _gain(before[s["example_id"]], s, domain)) for s in sample_responses(paths, "grpo", key, None)
                if s["example_id"] in before]
    improved = [pair for pair in improved if pair[1] > 0]
    improved.sort(key=lambda pair: -pair[1])  # stable: the first of equal gains in selection order
    title = "Fixed by GRPO" if domain == "shell" else "Improved most by GRPO (changed squares)"
    parts = [f"## {title} ({trained} actions)", ""]
    for sample, _ in improved[:count]:
        previous = before[sample["example_id"]]
        parts += [f"`{sample['example_id']}`: start {sample['initial_state']}, moves {', '.join(sample['actions'] or [])}; "
                  f"target {sample['target']}", "", f"after the warm-up ({_verdict(previous, domain)}):", "", "```",
                  previous["response"].strip() or "(empty)", "```", "",
                  f"after GRPO ({_verdict(sample, domain)}):", "", "```",
                  sample["response"].strip() or "(empty)", "```", ""]
    return parts if improved else []


def _per_square(scores: dict) -> float:
    return scores.get("accuracy") or 0.0


def _changed_fraction(scores: dict) -> float | None:
    total = scores.get("changed_total") or 0
    return scores.get("changed_correct", 0) / total if total else None


def significance(paths: Paths, domain: str, trained: str) -> dict:
    """GRPO against its own warm-up on the same test examples of the trained modality."""
    before, after = example_scores(paths, "sft", trained), example_scores(paths, "grpo", trained)
    if domain == "shell":
        test = mcnemar_exact(*paired_outcomes({k: _per_square(v) >= 1.0 for k, v in before.items()},
                                              {k: _per_square(v) >= 1.0 for k, v in after.items()}))
        return {"grpo_vs_sft_p": test["p_value"],
                "grpo_vs_sft": {**test, "setting": trained, "test": "McNemar exact (two-sided), paired by example"}}
    squares = paired_scores({k: _per_square(v) for k, v in before.items()},
                            {k: _per_square(v) for k, v in after.items()})
    changes = paired_scores({k: _changed_fraction(v) for k, v in before.items()},
                            {k: _changed_fraction(v) for k, v in after.items()})
    square, changed = paired_wilcoxon(*squares), paired_wilcoxon(*changes)
    square_mean, changed_mean = paired_mean_test(*squares), paired_mean_test(*changes)
    boards = board_transitions({k: (bool(v.get("valid")), _per_square(v)) for k, v in before.items()},
                               {k: (bool(v.get("valid")), _per_square(v)) for k, v in after.items()},
                               reads=_reads(paths, domain, trained))
    return {"grpo_vs_sft_p": square["p_value"],
            "grpo_vs_sft": {**square, "setting": trained, "score": "per-example per-square accuracy"},
            "grpo_vs_sft_p_changed": changed["p_value"],
            "grpo_vs_sft_changed": {**changed, "setting": trained,
                                    "score": "per-example changed-square accuracy (boards with a changed square)"},
            "grpo_vs_sft_mean_p": square_mean["p_value"],
            "grpo_vs_sft_mean_p_changed": changed_mean["p_value"],
            "grpo_vs_sft_mean": {"per_square": square_mean, "changed_squares": changed_mean, "setting": trained},
            "grpo_vs_sft_boards": {**boards, "setting": trained}}


def _reads(paths: Paths, domain: str, key: str) -> dict[str, tuple[int, int]]:
    """Per example id of setting `key`, how many of its actions the warm-up's and GRPO's answers restate right."""
    counts = {stage: {str(r["example_id"]): actions_restated_right(r["response"], r["actions"], domain)
                      for r in sample_responses(paths, stage, key, None)} for stage in ("sft", "grpo")}
    return {example: (read, counts["grpo"].get(example, 0)) for example, read in counts["sft"].items()}


def actions_read_right(paths: Paths, domain: str, modalities: list[str]) -> dict:
    """Per modality and stage, the share of the actions that the answers restate right at their own step
    (rewards.transcription): reading apart from tracking. None where no answer restates any."""
    return {m: {stage: transcription_rate(sample_responses(paths, stage, f"{domain}-{m}", None), domain)
                for stage in EVAL_NAMES} for m in modalities}


def reading_line(read: dict, trained: str) -> str | None:
    """One sentence of `actions_read_right`, or None where no stage's answers restate their actions."""
    parts = []
    for modality, stages in read.items():
        if all(value is None for value in stages.values()):
            continue
        mark = "trained" if modality == trained else "held out"
        cells = ", ".join(f"{STAGE_WORDS[stage]} {'-' if value is None else f'{100 * value:.1f}%'}"
                          for stage, value in stages.items())
        parts.append(f"{modality} actions ({mark}) {cells}")
    if not parts:
        return None
    return ("Actions restated right at their own step (reading, apart from tracking the state through them; -: no "
            "answer restates any): " + "; ".join(parts) + ".")


def invalid_boards(paths: Paths, modalities: list[str]) -> dict:
    """Per modality and stage, the chess answers the evaluator rejected, by where they first write a rank that is
    not 8 squares wide (rewards.invalid_boards)."""
    return {m: {stage: invalid_causes(sample_responses(paths, stage, f"chess-{m}", None)) for stage in EVAL_NAMES}
            for m in modalities}


def invalid_boards_line(causes: dict, trained: str) -> str | None:
    """One sentence on the trained modality's rejected boards after training, or None where there are none."""
    cells = [f"{STAGE_WORDS[stage]} {c['invalid']} ({c['step']} in a step, {c['final']} in the final FEN, "
             f"{c['no_answer']} with no final FEN, {c['other']} other)"
             for stage, c in causes[trained].items() if stage != "base" and c["invalid"]]
    if not cells:
        return None
    return (f"Boards with no parseable FEN ({trained} actions), by where the answer first writes a rank that is not 8 "
            "squares wide or not 8 ranks: " + "; ".join(cells) + ".")


def build_summary(config: dict, paths: Paths) -> dict:
    domain = config["domain"]
    summaries = {stage: json.loads((paths.eval_dir(stage) / "summary.json").read_text()) for stage in EVAL_NAMES}
    trained = setting_key(config)
    if domain == "chess":
        for stage in EVAL_NAMES:
            summaries[stage]["game_start_baseline"] = game_start_baseline(paths, stage, trained)
    keys = [f"{domain}-{m}" for m in config["evaluation"]["modalities"]]
    return {
        **summaries,
        "setting": describe(config),
        "accuracy": {stage: {key: summaries[stage][key]["accuracy"] for key in keys} for stage in EVAL_NAMES},
        **significance(paths, domain, trained),
        "actions_read_right": actions_read_right(paths, domain, config["evaluation"]["modalities"]),
        **({"invalid_boards": invalid_boards(paths, config["evaluation"]["modalities"])} if domain == "chess" else {}),
    }


def significance_line(summary: dict, domain: str, trained: str) -> str:
    if domain == "shell":
        test = summary["grpo_vs_sft"]
        return (f"GRPO vs warm-up on the same {test['count']} {trained} examples (McNemar exact): {test['gained']} "
                f"fixed, {test['lost']} broken, p = {test['p_value']:.3g}.")
    square, changed = summary["grpo_vs_sft"], summary["grpo_vs_sft_changed"]
    return (f"GRPO vs warm-up on the same {square['count']} {trained} examples ({square['test']}): per-square "
            f"scores {square['improved']} better, {square['worsened']} worse, mean difference "
            f"{100 * square['mean_difference']:+.2f} points, {_ranks(square)}p = {square['p_value']:.3g}; "
            f"changed-square scores ({changed['count']} boards with a changed square) {changed['improved']} better, "
            f"{changed['worsened']} worse, mean difference {100 * changed['mean_difference']:+.2f} points, "
            f"{_ranks(changed)}p = {changed['p_value']:.3g}." + _mean_test_clause(summary) + _boards_clause(summary))


def _ranks(test: dict) -> str:
    """The signed ranks' lean, which is the direction Wilcoxon's p is for (older summaries lack the sums)."""
    lean = rank_lean(test)
    if lean is None:
        return ""
    words = {"after": "GRPO's way", "before": "against GRPO", "neither": "neither way"}[lean]
    return f"rank sums {test['positive_rank_sum']:,.0f} better / {test['negative_rank_sum']:,.0f} worse ({words}), "


def _boards_clause(summary: dict) -> str:
    boards = summary["grpo_vs_sft_boards"]
    accepted = boards["better"] + boards["worse"] + boards["same"]
    return (f" Boards: {boards['made_valid']} rejected by the warm-up and accepted after GRPO, "
            f"{boards['made_invalid']} the reverse, {boards['both_invalid']} rejected by both; of the {accepted} "
            f"accepted by both, {boards['better']} better per square{_reading(boards, 'better', 'more')}, "
            f"{boards['worse']} worse{_reading(boards, 'worse', 'fewer')}.")


def _reading(boards: dict, moved: str, way: str) -> str:
    """`(n of them restating more moves right)`: whether a board moved with the reading of its moves."""
    reading = boards.get("reading")
    if not reading or not boards[moved]:
        return ""
    return f" ({reading[moved][way]} of them restating {way} moves right)"


def _mean_test_clause(summary: dict) -> str:
    mean = summary["grpo_vs_sft_mean"]
    return (f" The {mean['per_square']['test']}: p = {mean['per_square']['p_value']:.3g} per square, "
            f"{mean['changed_squares']['p_value']:.3g} changed squares.")


def write_report(config: dict, paths: Paths, seconds: dict, machine: dict | None = None) -> dict:
    summary = build_summary(config, paths)
    domain = config["domain"]
    modalities = config["evaluation"]["modalities"]
    trained = config["trained_modality"]
    stages = {s: summary[s] for s in EVAL_NAMES}
    figure = accuracy_figure(paths.root / "accuracy.png", stages, domain, trained, modalities)
    checks = warmup_checks(paths.sft)
    perception_checks = warmup_checks(paths.perception) if "perception" in config else None
    curves = write_curves(paths, checks, perception_checks)
    write_samples(paths, domain, modalities, config["evaluation"]["samples_per_stage"], trained)
    n = config["evaluation"]["limit"]
    before_report = sum(v for k, v in seconds.items() if k != "report")
    name = DOMAIN_NAMES[domain]
    metric = "accuracy" if domain == "shell" else "per-square accuracy"
    lines = [
        f"# {name}, trained on {trained} actions ({setting_key(config)}): tiny Gemma 3 VLM, SFT warm-up then GRPO",
        "",
        f"{metric.capitalize()} (%) on {n} test examples with {config['data']['num_actions']} "
        f"{ACTION_WORDS[domain]} per modality, chain-of-thought prompt, greedy decoding; ± is the half-width of the "
        f"95% {'Wilson' if domain == 'shell' else 'clustered normal'} interval. " + trained_sentence(config),
        "",
        results_table(stages, domain, trained, modalities),
        "",
    ]
    if domain == "chess":
        lines += ["Every chess metric (%; invalid: answers with no parseable FEN):", "",
                  chess_metrics_table(stages, trained, modalities), ""]
        if config["data"]["num_actions"] != 10:
            lines += [f"The paper's rows are at 10 moves; this run is at {config['data']['num_actions']} moves, so "
                      "its game-start baseline is higher and the two are not directly comparable.", ""]
    reading = reading_line(summary["actions_read_right"], trained)
    rejected = invalid_boards_line(summary["invalid_boards"], trained) if domain == "chess" else None
    lines += [
        significance_line(summary, domain, trained),
        "",
        *([reading, ""] if reading else []),
        *([rejected, ""] if rejected else []),
        "The paper's rows are Gemma 3 4B IT trained with GRPO on the official data, shown for scale.",
        "",
        f"![accuracy]({figure.name})",
        "",
        *targets_section(setting_checks(setting_key(config), {**summary, "seconds": {"total": before_report}})),
        "## Training curves",
        "",
    ]
    if "perception" in config:
        lines += [_warmup_stop_line("perception warm-up (one action image -> its action text)", perception_checks,
                                    config["perception"].get("stop_at_accuracy")), ""]
    lines += [
        _warmup_stop_line("warm-up", checks, config["sft"].get("stop_at_accuracy")),
        "",
        *[f"![{path.stem}]({path.name})" for path in curves],
        "",
        "Sample completions per stage: [samples.md](samples.md).",
        "",
        "## Wall time (s)",
        "",
        "| Stage | Seconds |", "|---|---|",
        *[f"| {stage} | {value:.1f} |" for stage, value in seconds.items() if stage != "report"],
        f"| total (before the report) | {before_report:.1f} |",
        "",
        *([probe_line(machine["start"], machine.get("end")), ""] if machine else []),
    ]
    (paths.root / "report.md").write_text("\n".join(lines))
    return summary
