"""PNG plots of a run: accuracy against number of actions, and against the fraction of image actions (95% bars)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _point(entry: dict) -> tuple[float, float, float]:
    value = 100 * entry["accuracy"]
    lower = 100 * entry.get("accuracy_ci_lower", entry["accuracy"])
    upper = 100 * entry.get("accuracy_ci_upper", entry["accuracy"])
    return value, max(0.0, value - lower), max(0.0, upper - value)


def _modality_label(setting: dict) -> str:
    if setting["modality"] == "mixed":
        return f"mixed {setting['image_fraction']:g}"
    return setting["modality"]


def _image_fraction(setting: dict) -> float:
    return {"text": 0.0, "image": 1.0}.get(setting["modality"], setting.get("image_fraction") or 0.0)


def _plot(path: Path, title: str, xlabel: str, series: dict, log_x: bool = False) -> Path:
    figure, axes = plt.subplots(figsize=(6, 4))
    for label, points in sorted(series.items()):
        points.sort()
        xs = [p[0] for p in points]
        ys = [p[1][0] for p in points]
        errors = [[p[1][1] for p in points], [p[1][2] for p in points]]
        axes.errorbar(xs, ys, yerr=errors, marker="o", capsize=3, label=label)
    if log_x:
        axes.set_xscale("log")
    axes.set_title(title)
    axes.set_xlabel(xlabel)
    axes.set_ylabel("accuracy (%), 95% interval")
    axes.set_ylim(0, 100)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def write_plots(out_dir, config: dict, summary: dict) -> list[Path]:
    out_dir = Path(out_dir)
    settings = {key: s for key, s in config["settings"].items() if key in summary}
    written = []
    domains = sorted({s["domain"] for s in settings.values()})
    for domain in domains:
        mine = {key: s for key, s in settings.items() if s["domain"] == domain}
        by_length = defaultdict(list)
        for key, s in mine.items():
            by_length[(_modality_label(s), s["style"])].append((s["num_actions"], _point(summary[key])))
        if len({s["num_actions"] for s in mine.values()}) > 1:
            series = {f"{modality}, {style}": pts for (modality, style), pts in by_length.items()}
            path = out_dir / f"{domain}_accuracy_vs_actions.png"
            written.append(_plot(path, f"{domain}: accuracy vs number of actions", "number of actions", series, True))
        by_fraction = defaultdict(list)
        for key, s in mine.items():
            by_fraction[(s["style"], s["num_actions"])].append((_image_fraction(s), _point(summary[key])))
        has_mixed = any(s["modality"] == "mixed" for s in mine.values())
        if has_mixed and any(len({x for x, _ in pts}) > 1 for pts in by_fraction.values()):
            series = {f"{style}, {length} actions": pts for (style, length), pts in by_fraction.items()}
            path = out_dir / f"{domain}_accuracy_vs_image_fraction.png"
            written.append(_plot(path, f"{domain}: accuracy vs image fraction", "fraction of image actions", series))
    return written
