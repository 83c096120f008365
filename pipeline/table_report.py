"""runs/table/report.md and table.png: the four settings in the paper's Table 6.9 layout."""

from __future__ import annotations

from pathlib import Path

from common.machine import PROBE_SIZE
from pipeline.config import TRAINED_MODALITIES as MODALITIES  # text and image: the columns of Table 6.9
from pipeline.config import warmup_is_mixed  # a warm-up on both: what its held-out modality is held out of
from pipeline.report import CHESS_METRICS, DOMAIN_NAMES, PAPER_ROWS, interval_errors, metric_cell
from pipeline.targets import targets_section

STAGES = ("base", "sft", "grpo")
STAGE_NAMES = {"base": "base", "sft": "SFT warm-up", "grpo": "GRPO"}


def _entry(summary: dict, stage: str, domain: str, modality: str) -> dict | None:
    return summary.get(stage, {}).get(f"{domain}-{modality}")


def _p(value: float | None) -> str:
    return "-" if value is None else f"{value:.2g}"


def _row_label(stage: str, trained: str, perception: bool, mixed: bool = False) -> str:
    if stage == "base":
        return f"Tiny Gemma 3, base (random weights; recipe trained on {trained})"
    if stage == "sft":
        return f"+ {'perception and ' if perception else ''}SFT warm-up, {'text and image' if mixed else trained}"
    return f"+ GRPO {trained}"


def domain_table(domain: str, summaries: dict, configs: dict) -> list[str]:
    """Our rows (per trained modality: base, + SFT, + GRPO) and the paper's, text and image columns."""
    lines = ["| Model | Text | Image | GRPO vs warm-up p |", "|---|---|---|---|",
             f"| **{DOMAIN_NAMES[domain]}, tiny models (this table)** | | | |"]
    for trained in MODALITIES:
        key = f"{domain}-{trained}"
        if key not in summaries:
            continue
        summary, config = summaries[key], configs.get(key, {})
        for stage in STAGES:
            cells = [metric_cell(_entry(summary, stage, domain, m)) for m in MODALITIES]
            p = ""
            if stage == "grpo":
                p = _p(summary.get("grpo_vs_sft_p"))
                if domain == "chess":
                    p = f"{p} (per square), {_p(summary.get('grpo_vs_sft_p_changed'))} (changed)"
                    if summary.get("grpo_vs_sft_mean_p") is not None:
                        p += (f"; mean test {_p(summary['grpo_vs_sft_mean_p'])}, "
                              f"{_p(summary.get('grpo_vs_sft_mean_p_changed'))}")
            label = _row_label(stage, trained, "perception" in config, warmup_is_mixed(config))
            lines.append(f"| {label} | {' | '.join(cells)} | {p} |")
    if domain == "chess":
        start = next((s["base"].get("game_start_baseline") for k, s in summaries.items()
                      if k.startswith("chess-") and s["base"].get("game_start_baseline")), None)
        if start:
            lines.append(f"| Game start (predict the initial board) | {metric_cell(start)} | {metric_cell(start)} | |")
    lines.append(f"| **{DOMAIN_NAMES[domain]}, paper (Table 6.9, Gemma 3 4B IT, 10 actions)** | | | |")
    for label, text, image in PAPER_ROWS[domain]:
        lines.append(f"| {label} | {text[0]:.1f} ± {text[1]:.1f} | {image[0]:.1f} ± {image[1]:.1f} | |")
    return lines


def chess_detail(summaries: dict) -> list[str]:
    header = "| Setting | Stage | Actions | " + " | ".join(title for _, title, _ in CHESS_METRICS) + " | Game start |"
    lines = [header, "|" + "---|" * (len(CHESS_METRICS) + 4)]
    for trained in MODALITIES:
        key = f"chess-{trained}"
        if key not in summaries:
            continue
        for stage in STAGES:
            start = summaries[key][stage].get("game_start_baseline")
            for modality in MODALITIES:
                entry = _entry(summaries[key], stage, "chess", modality)
                if entry is None:
                    continue
                mark = "trained" if modality == trained else "held out"
                cells = [metric_cell(entry, metric) for metric, _, _ in CHESS_METRICS]
                lines.append(f"| {key} | {STAGE_NAMES[stage]} | {modality} ({mark}) | {' | '.join(cells)} | "
                             f"{metric_cell(start)} |")
    return lines


def transfer_sentence(summaries: dict, configs: dict | None = None) -> str:
    """What the held-out columns show: the held-out change from warm-up to GRPO beside the trained one (held out
    of GRPO: a recipe whose warm-up mixed both modalities is said to)."""
    parts = []
    for key, summary in summaries.items():
        if key == "seeds" or "-" not in key:
            continue
        domain, trained = key.split("-", 1)
        held = next(m for m in MODALITIES if m != trained)
        metric = "changed_square_accuracy" if domain == "chess" else "accuracy"
        values = {}
        for modality in (trained, held):
            sft, grpo = _entry(summary, "sft", domain, modality), _entry(summary, "grpo", domain, modality)
            if not sft or not grpo or sft.get(metric) is None or grpo.get(metric) is None:
                break
            values[modality] = 100 * (grpo[metric] - sft[metric])
        if len(values) == 2:
            what = "changed squares" if domain == "chess" else "accuracy"
            mixed = ", its warm-up on both" if warmup_is_mixed((configs or {}).get(key, {})) else ""
            parts.append(f"{key}: {values[trained]:+.1f} points trained vs {values[held]:+.1f} held out "
                         f"({what}{mixed})")
    if not parts:
        return ""
    return ("Transfer: GRPO's change over its own warm-up, trained vs held-out modality, is " + "; ".join(parts) +
            ". A held-out change near zero, or inside its interval, means what GRPO taught stays in the modality "
            "it was trained on.")


def seeds_section(seeds: dict) -> list[str]:
    runs, spread = seeds["runs"], seeds["spread"]
    lines = [f"## {seeds['setting']} over seeds", "",
             "| Seed | Base | SFT warm-up | GRPO | GRPO vs warm-up p | Seconds |", "|---|---|---|---|---|---|"]
    for seed, entry in runs.items():
        acc = entry["accuracy"]
        lines.append(f"| {seed} | {100 * acc['base']:.1f} | {100 * acc['sft']:.1f} | {100 * acc['grpo']:.1f} | "
                     f"{_p(entry['grpo_vs_sft_p'])} | {entry['seconds'].get('total', 0):.0f} |")
    count = spread["grpo"]["count"]
    if count == 1:  # one seed has no spread: its row is the whole story
        return lines + ["", 'Text accuracy (%) on the test split, 1 seed; `make table SEEDS="0 1 2"` gives the '
                        "mean and spread over seeds.", ""]
    cells = [f"{100 * spread[s]['mean']:.1f} ± {100 * spread[s]['std']:.1f} (min {100 * spread[s]['min']:.1f})"
             for s in STAGES]
    lines += [f"| mean ± sd | {' | '.join(cells)} | | |", "",
              f"Text accuracy (%) on the test split, {count} seeds; sd is the sample standard "
              "deviation over seeds.", ""]
    return lines


def seconds_section(summaries: dict) -> list[str]:
    names = []
    for key, summary in summaries.items():
        for stage in summary.get("seconds", {}):
            if stage not in names:
                names.append(stage)
    keys = [k for k in summaries if k != "seeds"]
    lines = ["## Wall time per stage (s)", "", "| Stage | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
    for stage in names:
        cells = [f"{summaries[k].get('seconds', {}).get(stage, 0):.1f}" if stage in summaries[k].get("seconds", {})
                 else "-" for k in keys]
        lines.append(f"| {stage} | {' | '.join(cells)} |")
    if any("machine" in summaries[k] for k in keys):
        cells = [_probe_cell(summaries[k]) for k in keys]
        lines += [f"| matmul probe, GFLOP/s at start / end | {' | '.join(cells)} |", "",
                  f"The probe is a float32 {PROBE_SIZE} x {PROBE_SIZE} matmul at each run's thread count, timed as the "
                  "run began and before its report: a setting's seconds compare with another run's only where their "
                  "probes agree."]
    return lines + [""]


def _probe_cell(summary: dict) -> str:
    machine = summary.get("machine")
    if not machine:
        return "-"
    threads = str(machine["start"]["threads"])
    ends = [machine[when]["matmul_gflops"][threads] for when in ("start", "end") if when in machine]
    return " / ".join(f"{value:.0f}" for value in ends)


def _panel(ax, summary: dict, key: str, metric: str) -> None:
    domain, trained = key.split("-", 1)
    for k, modality in enumerate((trained, next(m for m in MODALITIES if m != trained))):
        xs, ys, low, high = [], [], [], []
        for i, stage in enumerate(STAGES):
            entry = _entry(summary, stage, domain, modality)
            if not entry or entry.get(metric) is None:
                continue
            xs.append(i + (k - 0.5) * 0.38)
            ys.append(100 * entry[metric])
            below, above = interval_errors(entry, metric)
            low.append(below)
            high.append(above)
        label = f"{modality} ({'trained' if k == 0 else 'held out'})"
        bars = ax.bar(xs, ys, 0.38, yerr=[low, high], capsize=2, label=label,
                      color="tab:blue" if k == 0 else "tab:orange", alpha=1.0 if k == 0 else 0.75)
        ax.bar_label(bars, fmt="%.0f", fontsize=6, padding=1)
    if domain == "shell":
        ax.axhline(100 / 3, color="grey", linestyle=":", linewidth=1, label="random shell")
    elif metric == "accuracy" and (summary["base"].get("game_start_baseline") or {}).get("accuracy") is not None:
        ax.axhline(100 * summary["base"]["game_start_baseline"]["accuracy"], color="grey", linestyle=":",
                   linewidth=1, label="game start")
    title = {"accuracy": "accuracy" if domain == "shell" else "per-square accuracy",
             "changed_square_accuracy": "changed-square accuracy"}[metric]
    ax.set_title(f"{key}: {title}", fontsize=8)
    ax.set_xticks(range(len(STAGES)), ["base", "SFT", "GRPO"], fontsize=7)
    ax.set_ylim(0, 115)
    ax.tick_params(axis="y", labelsize=7)
    ax.set_ylabel("% (95% intervals)", fontsize=7)
    ax.legend(frameon=False, fontsize=6, loc="upper left")


def table_figure(path: Path, summaries: dict) -> Path:
    """Shell on the top row (one panel per trained modality), chess below (per-square and changed-square accuracy
    per trained modality); bars per stage, trained vs held-out modality, 95% intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [[(key, "accuracy") for key in ("shell-text", "shell-image") if key in summaries],
            [(key, metric) for key in ("chess-text", "chess-image") if key in summaries
             for metric in ("accuracy", "changed_square_accuracy")]]
    rows = [row for row in rows if row]
    width = max(len(row) for row in rows)
    fig = plt.figure(figsize=(3.2 * width, 3.2 * len(rows)), dpi=150)
    grid = fig.add_gridspec(len(rows), width)
    for r, row in enumerate(rows):
        span = width // len(row)  # the shell row's two panels each take two chess columns
        for c, (key, metric) in enumerate(row):
            _panel(fig.add_subplot(grid[r, c * span:(c + 1) * span]), summaries[key], key, metric)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_table(out: Path, summaries: dict, configs: dict) -> Path:
    settings = {k: v for k, v in summaries.items() if k not in ("seeds", "targets")}
    figure = table_figure(out / "table.png", settings)
    actions = {key: config["data"]["num_actions"] for key, config in configs.items()}
    limits = {config["evaluation"]["limit"] for config in configs.values()}
    lines = ["# Table 6.9 in miniature: the paper's four GRPO settings on tiny models", "",
             f"Accuracy (%) on {', '.join(map(str, sorted(limits)))} test examples per modality (official selection "
             "rule), chain-of-thought prompt, greedy decoding; ± is the half-width of the 95% interval (Wilson for "
             "shell, clustered normal for chess). Chess is per-square accuracy here; its other metrics follow. "
             "Actions per example: " + ", ".join(f"{k} {v}" for k, v in actions.items()) + ".", ""]
    for domain in ("shell", "chess"):
        if any(k.startswith(domain) for k in settings):
            lines += domain_table(domain, settings, configs) + [""]
    if any(k.startswith("chess") for k in settings):
        lines += ["Chess, every metric (%; invalid: answers with no parseable FEN; game start: the initial board "
                  "as the answer on the same test rows):", ""] + chess_detail(settings) + [""]
        short = sorted({v for k, v in actions.items() if k.startswith("chess") and v != 10})
        if short:
            lines += [f"Chess runs here at {', '.join(map(str, short))} moves, not the paper's 10: its game-start "
                      "baseline is higher, and the paper's chess rows are for scale only.", ""]
    lines += ["Significance: GRPO against its own warm-up on the same test examples of the trained modality; "
              "McNemar's exact test (two-sided) for shell, a Wilcoxon signed-rank test (two-sided, zero differences "
              "dropped) on the per-example per-square and changed-square scores for chess, and beside it (\"mean test\") "
              "a paired sign-flip permutation test of the mean difference of the same scores, which is what the "
              "accuracy averages.", ""]
    sentence = transfer_sentence(settings, configs)
    if sentence:
        lines += [sentence, ""]
    lines += [f"![table]({figure.name})", ""]
    if "seeds" in summaries:
        lines += seeds_section(summaries["seeds"])
    if "targets" in summaries:
        lines += targets_section(summaries["targets"]["checks"])
    lines += seconds_section(settings)
    lines += ["Each setting's own report (training curves, samples): " +
              ", ".join(f"[{k}]({k}/report.md)" for k in settings) + ".", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
