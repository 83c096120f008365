"""PNG plots of a run: accuracy against number of actions, and against the fraction of image actions (95% bars)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import ticker  # noqa: E402


def _point(entry: dict) -> tuple[float, float, float] | None:
    """(value, error below, error above) in percent; no bar without an interval, no point without a value."""
    if entry.get("accuracy") is None:
        return None
    value = 100 * entry["accuracy"]
    lower, upper = entry.get("accuracy_ci_lower"), entry.get("accuracy_ci_upper")
    lower = value if lower is None else 100 * lower
    upper = value if upper is None else 100 * upper
    return value, max(0.0, value - lower), max(0.0, upper - value)


def _modality_label(setting: dict) -> str:
    if setting["modality"] == "mixed":
        return f"mixed {setting['image_fraction']:g}"
    return setting["modality"]


def _image_fraction(setting: dict) -> float:
    return {"text": 0.0, "image": 1.0}.get(setting["modality"], setting.get("image_fraction") or 0.0)


def _plot(path: Path, title: str, xlabel: str, series: dict, *, lengths_axis: bool) -> Path:
    """One line per series (in the given order) with 95% error bars; the legend sits outside the axes."""
    figure, axes = plt.subplots(figsize=(7.5, 4.2))
    xs_all = set()
    for label, points in series.items():
        points.sort()
        xs = [p[0] for p in points]
        xs_all.update(xs)
        errors = [[p[1][1] for p in points], [p[1][2] for p in points]]
        axes.errorbar(xs, [p[1][0] for p in points], yerr=errors, marker="o", capsize=3, label=label)
    if lengths_axis:  # lengths grow geometrically (1, 2, 5, 10, 20, 50, 100): log scale, ticks at the lengths run
        axes.set_xscale("log")
        axes.set_xticks(sorted(xs_all))
        axes.xaxis.set_major_formatter(ticker.ScalarFormatter())
        axes.xaxis.set_minor_locator(ticker.NullLocator())
    else:
        axes.xaxis.set_major_formatter(ticker.PercentFormatter(xmax=1.0))
    axes.yaxis.set_major_formatter(ticker.PercentFormatter(xmax=100))
    axes.set_title(title)
    axes.set_xlabel(xlabel)
    axes.set_ylabel("accuracy (95% interval)")
    axes.set_ylim(0, 100)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def _modality_order(setting: dict) -> tuple:
    return ({"text": 0, "mixed": 1, "image": 2}[setting["modality"]], setting.get("image_fraction") or 0.0)


def write_plots(out_dir, config: dict, summary: dict) -> list[Path]:
    out_dir = Path(out_dir)
    label = config.get("label") or config["model"]
    settings = {key: s for key, s in config["settings"].items() if key in summary}
    written = []
    domains = sorted({s["domain"] for s in settings.values()})
    for domain in domains:
        mine = sorted(((key, s) for key, s in settings.items() if s["domain"] == domain),
                      key=lambda item: (_modality_order(item[1]), item[1]["style"], item[1]["num_actions"]))
        by_length = defaultdict(list)
        for key, s in mine:
            if (point := _point(summary[key])) is not None:
                by_length[f"{_modality_label(s)}, {s['style']}"].append((s["num_actions"], point))
        if len({s["num_actions"] for _, s in mine}) > 1:
            path = out_dir / f"{domain}_accuracy_vs_actions.png"
            title = f"{label}: {domain} accuracy vs number of actions"
            written.append(_plot(path, title, "number of actions", dict(by_length), lengths_axis=True))
        by_fraction = defaultdict(list)
        for key, s in sorted(mine, key=lambda item: (item[1]["style"], item[1]["num_actions"])):
            name = f"{s['style']}, {s['num_actions']} action{'s' if s['num_actions'] != 1 else ''}"
            if (point := _point(summary[key])) is not None:
                by_fraction[name].append((_image_fraction(s), point))
        has_mixed = any(s["modality"] == "mixed" for _, s in mine)
        if has_mixed and any(len({x for x, _ in pts}) > 1 for pts in by_fraction.values()):
            path = out_dir / f"{domain}_accuracy_vs_image_fraction.png"
            title = f"{label}: {domain} accuracy vs image fraction"
            written.append(_plot(path, title, "image actions (fraction of all actions)", dict(by_fraction),
                                 lengths_axis=False))
    return written
