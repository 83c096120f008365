"""End-of-run outputs of the cross-modal evaluation: the Table 6.9-style table and the accuracy-vs-step plot."""

from __future__ import annotations

import os

from common.files import read_jsonl
from grpo.config import modality_key

EVAL_LOG_NAME = "cross_modal_eval.jsonl"
TABLE_NAME = "cross_modal_table.md"
PLOT_NAME = "cross_modal_eval.png"


REPRESENTATIONS_KIND = "representations"  # the `kind` of a line holding the per-layer representation figures
REPRESENTATIONS_PLOT_NAME = "cross_modal_representations.png"


def _all_lines(path: str) -> list[dict]:
    return read_jsonl(path, lambda line: isinstance(line, dict) and isinstance(line.get("step"), int),
                      "cross-modal evaluation line")[0]


def read_eval_lines(path: str) -> list[dict]:
    """The accuracy lines of an evaluation log (one per step and modality). A last line cut short by a kill is
    left out; an unreadable line anywhere else raises common.files.CorruptFileError naming it, as the
    evaluation's response files do."""
    return [line for line in _all_lines(path) if line.get("kind") != REPRESENTATIONS_KIND]


def read_representation_lines(path: str) -> list[dict]:
    """The representation lines of an evaluation log (one per step: `layers`, the per-layer figures)."""
    return [line for line in _all_lines(path) if line.get("kind") == REPRESENTATIONS_KIND]


def _cell(line: dict | None) -> str:
    if line is None or line.get("accuracy") is None:
        return "n/a"
    if line.get("accuracy_ci_lower") is None or line.get("accuracy_ci_upper") is None:
        return f"{100 * line['accuracy']:.1f}"  # too few examples for an interval
    accuracy, lower, upper = (100 * line[k] for k in ("accuracy", "accuracy_ci_lower", "accuracy_ci_upper"))
    if abs((upper - accuracy) - (accuracy - lower)) < 0.05:
        return f"{accuracy:.1f} ± {(upper - lower) / 2:.1f}"
    return f"{accuracy:.1f} [{lower:.1f}, {upper:.1f}]"  # lopsided near 0 or 100%: the interval itself


def _columns(lines: list[dict]) -> list[str]:
    keys = {modality_key(line["modality"], line.get("image_fraction")) for line in lines}
    ordered = [k for k in ("text", "image") if k in keys]
    return ordered + sorted(keys - {"text", "image"})


def cross_modal_table(lines: list[dict], domain: str, trained_modality: str | None = None) -> str:
    """Markdown: base (first evaluated step) vs. trained (last step), one column per modality, 95% intervals."""
    lines = [line for line in lines if line["domain"] == domain]
    if not lines:
        return ""
    columns = _columns(lines)
    by_step: dict[int, dict[str, dict]] = {}
    for line in lines:
        by_step.setdefault(line["step"], {})[modality_key(line["modality"], line.get("image_fraction"))] = line
    first, last = min(by_step), max(by_step)
    trained = f"+ GRPO {trained_modality.upper()}" if trained_modality else "+ GRPO"
    rows = [(f"BASE (step {first})", by_step[first])]
    if last != first:
        rows.append((f"{trained} (step {last})", by_step[last]))
    header = "| MODEL | " + " | ".join(c.upper() for c in columns) + " |"
    out = [
        f"Entity tracking accuracy (%), {domain}, validation subset of {lines[0]['count']} examples; "
        "± is half the 95% confidence interval ([low, high] where it is lopsided).",
        "",
        header,
        "|" + "---|" * (len(columns) + 1),
        f"| **{'SHELL GAME' if domain == 'shell' else 'CHESS'}** |" + " |" * len(columns),
    ]
    out += ["| " + name + " | " + " | ".join(_cell(cells.get(c)) for c in columns) + " |" for name, cells in rows]
    return "\n".join(out) + "\n"


def cross_modal_plot(lines: list[dict], domain: str, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = sorted((line for line in lines if line["domain"] == domain), key=lambda line: line["step"])
    figure, axis = plt.subplots(figsize=(6, 4))
    for key in _columns(lines):
        series = [line for line in lines if modality_key(line["modality"], line.get("image_fraction")) == key
                  and line.get("accuracy") is not None]
        steps = [line["step"] for line in series]
        axis.plot(steps, [100 * line["accuracy"] for line in series], marker="o", label=key)
        # a line without an interval (too few examples) shades nothing around its point
        bounds = [(line.get("accuracy_ci_lower"), line.get("accuracy_ci_upper")) for line in series]
        axis.fill_between(steps, [100 * (lo if lo is not None else line["accuracy"]) for (lo, _), line in zip(bounds, series)],
                          [100 * (hi if hi is not None else line["accuracy"]) for (_, hi), line in zip(bounds, series)],
                          alpha=0.2)
    axis.set_xlabel("training step")
    axis.set_ylabel("accuracy (%)")
    axis.set_title(f"{domain}: cross-modal accuracy during GRPO")
    axis.set_ylim(0, 100)
    axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def representations_plot(lines: list[dict], domain: str, path: str) -> None:
    """Per-layer text-image CKA and text->image probe accuracy against the training step, one line per layer."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = sorted((line for line in lines if line["domain"] == domain), key=lambda line: line["step"])
    steps = [line["step"] for line in lines]
    layers = [layer["layer"] for layer in lines[0]["layers"]]
    figure, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for index, layer in enumerate(layers):
        colour = plt.cm.viridis(index / max(1, len(layers) - 1))
        axes[0].plot(steps, [line["layers"][index]["cka"] for line in lines], marker="o", markersize=3,
                     color=colour, label=f"layer {layer}")
        axes[1].plot(steps, [line["layers"][index]["probe_text_to_image"] for line in lines], marker="o",
                     markersize=3, color=colour, label=f"layer {layer}")
    axes[0].plot(steps, [max(layer["cka_shuffled"] for layer in line["layers"]) for line in lines], "k:",
                 label="chance (shuffled, highest layer)")
    axes[1].plot(steps, [lines[0]["layers"][0]["probe_chance"]] * len(steps), "k:", label="majority class")
    axes[0].set(title=f"{domain}: text vs image CKA (action-span mean)", xlabel="training step", ylabel="linear CKA",
                ylim=(0, 1.02))
    axes[1].set(title="state probe trained on text, tested on image", xlabel="training step",
                ylabel="held-out accuracy", ylim=(0, 1.02))
    for axis in axes:
        axis.grid(alpha=0.3)
        axis.legend(fontsize=6, frameon=False)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def write_cross_modal_report(output_dir: str, domain: str, trained_modality: str | None = None) -> list[str]:
    """Write the table and the plots from output_dir/cross_modal_eval.jsonl; returns the paths written."""
    path = os.path.join(output_dir, EVAL_LOG_NAME)
    lines = read_eval_lines(path)
    written = []
    if any(line["domain"] == domain for line in lines):
        table_path = os.path.join(output_dir, TABLE_NAME)
        with open(table_path, "w") as handle:
            handle.write(cross_modal_table(lines, domain, trained_modality))
        plot_path = os.path.join(output_dir, PLOT_NAME)
        cross_modal_plot(lines, domain, plot_path)
        written += [table_path, plot_path]
    representation_lines = [line for line in read_representation_lines(path) if line["domain"] == domain]
    if representation_lines:
        plot_path = os.path.join(output_dir, REPRESENTATIONS_PLOT_NAME)
        representations_plot(representation_lines, domain, plot_path)
        written.append(plot_path)
    return written
