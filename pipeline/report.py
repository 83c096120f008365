"""runs/demo/: summary.json, report.md (the paper's Table 6.9 layout), training curves and sample completions."""

from __future__ import annotations

import json
from pathlib import Path

from pipeline.stages import DOMAIN, Paths, outcomes, sample_responses, trainer_log
from pipeline.stats import mcnemar_exact, paired_outcomes

STAGE_ROWS = (("base", "Tiny Gemma 3 (base, random weights)"), ("sft", "+ SFT warm-up {m}"), ("grpo", "+ GRPO {m}"))
# Table 6.9 of the paper, Shell Game, 10 actions, chain-of-thought (percent, 95% half-width).
PAPER_ROWS = (
    ("Gemma 3 4B IT (base)", (37.6, 4.2), (32.8, 4.1)),
    ("+ GRPO text", (92.2, 2.4), (27.4, 3.9)),
    ("+ GRPO image", (39.4, 4.3), (90.4, 2.6)),
    ("GPT-4o-mini", (66.2, 4.1), (33.8, 4.1)),
    ("Gemma 3 27B IT", (56.8, 4.3), (30.4, 4.0)),
)
EVAL_NAMES = ("base", "sft", "grpo")


def _cell(entry: dict | None) -> str:
    if not entry or entry.get("accuracy") is None:
        return "-"
    if entry.get("accuracy_ci_lower") is None or entry.get("accuracy_ci_upper") is None:
        return f"{100 * entry['accuracy']:.1f}"  # too few examples for an interval
    half = (entry["accuracy_ci_upper"] - entry["accuracy_ci_lower"]) / 2
    return f"{100 * entry['accuracy']:.1f} ± {100 * half:.1f}"


def _paper_cell(value: tuple[float, float]) -> str:
    return f"{value[0]:.1f} ± {value[1]:.1f}"


def results_table(summaries: dict, trained: str, modalities: list[str]) -> str:
    columns = ["text", "image"]
    lines = ["| Model | Text | Image |", "|---|---|---|", "| **Shell Game, this run** | | |"]
    for stage, label in STAGE_ROWS:
        cells = [_cell(summaries[stage].get(f"{DOMAIN}-{m}")) if m in modalities else "-" for m in columns]
        lines.append(f"| {label.format(m=trained)} | {' | '.join(cells)} |")
    lines.append("| **Shell Game, paper (Table 6.9)** | | |")
    for label, text, image in PAPER_ROWS:
        lines.append(f"| {label} | {_paper_cell(text)} | {_paper_cell(image)} |")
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


def accuracy_figure(path: Path, summaries: dict, trained: str, modalities: list[str]) -> Path:
    """Grouped bars: accuracy per stage and modality with 95% intervals, the trained modality marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.4), dpi=150)
    width = 0.8 / len(modalities)
    for k, modality in enumerate(modalities):
        xs, ys, errors = [], [], [[], []]
        for i, stage in enumerate(EVAL_NAMES):
            entry = summaries[stage].get(f"{DOMAIN}-{modality}")
            if not entry or entry.get("accuracy") is None:
                continue
            xs.append(i + (k - (len(modalities) - 1) / 2) * width)
            ys.append(100 * entry["accuracy"])
            # max(0, ...): the Wilson bounds of 0% or 100% can miss the point by a rounding error;
            # no bound (too few examples for an interval): no bar
            lower, upper = entry.get("accuracy_ci_lower"), entry.get("accuracy_ci_upper")
            errors[0].append(0.0 if lower is None else max(0.0, 100 * (entry["accuracy"] - lower)))
            errors[1].append(0.0 if upper is None else max(0.0, 100 * (upper - entry["accuracy"])))
        label = f"{modality} ({'trained' if modality == trained else 'held out'})"
        bars = ax.bar(xs, ys, width, yerr=errors, capsize=3, label=label)
        ax.bar_label(bars, fmt="%.1f", fontsize=7, padding=2)
    ax.axhline(100 / 3, color="grey", linestyle=":", linewidth=1, label="random shell")
    ax.set_xticks(range(len(EVAL_NAMES)), ["base", "SFT warm-up", "GRPO"])
    ax.set(ylabel="accuracy (%)", ylim=(0, 109), title="Shell Game, test split (95% intervals)")
    ax.legend(frameon=False, fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def warmup_checks(paths: Paths) -> list[dict]:
    from grpo.report import read_eval_lines
    from sft_warmup.early_stop import LOG_FILE

    return read_eval_lines(str(paths.sft / LOG_FILE))


def _warmup_stop_line(checks: list[dict], threshold: float | None) -> str:
    if not checks:
        return ""
    last = checks[-1]
    how = "stopped" if threshold is not None and last["accuracy"] >= threshold else \
        "ran to the end without reaching its stop accuracy; last check"
    return (f"The warm-up {how} at step {last['step']}: {100 * last['accuracy']:.0f}% greedy accuracy on "
            f"{last['count']} validation examples.")


def _moving_average(xy: tuple[list, list], window: int = 10) -> tuple[list, list]:
    """Trailing mean over `window` points: a step's reward comes from only a few prompts."""
    xs, ys = xy
    return xs, [sum(ys[max(0, i - window + 1):i + 1]) / (i + 1 - max(0, i - window + 1)) for i in range(len(ys))]


def write_curves(paths: Paths, checks: list[dict]) -> list[Path]:
    from grpo.report import EVAL_LOG_NAME, read_eval_lines

    sft_log, grpo_log = trainer_log(paths.sft), trainer_log(paths.grpo)
    written = [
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


def write_samples(paths: Paths, modalities: list[str], count: int, trained: str) -> Path:
    parts = ["# Sample completions (greedy, test split)", ""]
    for stage in EVAL_NAMES:
        for modality in modalities:
            parts.append(f"## {stage}, {modality} actions")
            for sample in sample_responses(paths, stage, f"{DOMAIN}-{modality}", count):
                verdict = "correct" if sample["correct"] else "wrong"
                parts += [f"`{sample['example_id']}`: start {sample['initial_state']}, moves "
                          f"{', '.join(sample['actions'] or [])}; target {sample['target']} ({verdict})", "",
                          "```", sample["response"].strip() or "(empty)", "```", ""]
    parts += _fixed_by_grpo(paths, trained, count)
    path = paths.root / "samples.md"
    path.write_text("\n".join(parts))
    return path


def _fixed_by_grpo(paths: Paths, trained: str, count: int) -> list[str]:
    """The first examples that the warm-up got wrong and GRPO right, both answers side by side."""
    key = f"{DOMAIN}-{trained}"
    before = {s["example_id"]: s for s in sample_responses(paths, "sft", key, None)}
    fixed = [s for s in sample_responses(paths, "grpo", key, None)
             if s["correct"] and s["example_id"] in before and not before[s["example_id"]]["correct"]][:count]
    parts = [f"## Fixed by GRPO ({trained} actions)", ""]
    for sample in fixed:
        parts += [f"`{sample['example_id']}`: start {sample['initial_state']}, moves {', '.join(sample['actions'] or [])}; "
                  f"target {sample['target']}", "", "after the warm-up:", "", "```",
                  before[sample["example_id"]]["response"].strip() or "(empty)", "```", "", "after GRPO:", "", "```",
                  sample["response"].strip() or "(empty)", "```", ""]
    return parts if fixed else []


def build_summary(config: dict, paths: Paths) -> dict:
    summaries = {stage: json.loads((paths.eval_dir(stage) / "summary.json").read_text()) for stage in EVAL_NAMES}
    trained = f"{DOMAIN}-{config['trained_modality']}"
    before, after = paired_outcomes(outcomes(paths, "sft", trained), outcomes(paths, "grpo", trained))
    test = mcnemar_exact(before, after)
    keys = [f"{DOMAIN}-{m}" for m in config["evaluation"]["modalities"]]
    return {
        **summaries,
        "accuracy": {stage: {key: summaries[stage][key]["accuracy"] for key in keys} for stage in EVAL_NAMES},
        "grpo_vs_sft_p": test["p_value"],
        "grpo_vs_sft": {**test, "setting": trained, "test": "McNemar exact (two-sided), paired by example"},
    }


def write_report(config: dict, paths: Paths, seconds: dict) -> dict:
    summary = build_summary(config, paths)
    modalities = config["evaluation"]["modalities"]
    trained = config["trained_modality"]
    figure = accuracy_figure(paths.root / "accuracy.png", {s: summary[s] for s in EVAL_NAMES}, trained, modalities)
    checks = warmup_checks(paths)
    curves = write_curves(paths, checks)
    write_samples(paths, modalities, config["evaluation"]["samples_per_stage"], trained)
    test = summary["grpo_vs_sft"]
    n = config["evaluation"]["limit"]
    lines = [
        "# Shell Game: tiny Gemma 3 VLM, SFT warm-up then GRPO",
        "",
        f"Accuracy (%) on {n} test examples with {config['data']['num_actions']} swaps per modality, chain-of-thought "
        "prompt, greedy decoding; ± is the half-width of the 95% Wilson interval. The model is trained on "
        f"**{trained}** actions only; the other modality is held out.",
        "",
        results_table({s: summary[s] for s in EVAL_NAMES}, trained, modalities),
        "",
        f"GRPO vs warm-up on the same {test['count']} {trained} examples (McNemar exact): {test['gained']} fixed, "
        f"{test['lost']} broken, p = {test['p_value']:.3g}.",
        "",
        "The paper's rows are Gemma 3 4B IT trained with GRPO on the official data, shown for scale.",
        "",
        f"![accuracy]({figure.name})",
        "",
        "## Training curves",
        "",
        _warmup_stop_line(checks, config["sft"].get("stop_at_accuracy")),
        "",
        *[f"![{path.stem}]({path.name})" for path in curves],
        "",
        "Sample completions per stage: [samples.md](samples.md).",
        "",
        "## Wall time (s)",
        "",
        "| Stage | Seconds |", "|---|---|",
        *[f"| {stage} | {value:.1f} |" for stage, value in seconds.items() if stage != "report"],
        f"| total (before the report) | {sum(v for k, v in seconds.items() if k != 'report'):.1f} |",
        "",
    ]
    (paths.root / "report.md").write_text("\n".join(lines))
    return summary
