"""runs/transfer/: summary.json (one entry per recipe, `plain` included), report.md and its figures."""

from __future__ import annotations

import json
import os
from pathlib import Path

from common.machine import probe_line
from pipeline.report import interval_errors
from pipeline.stages import Paths, example_scores, sample_responses
from pipeline.stats import mcnemar_exact, paired_outcomes, paired_scores, paired_wilcoxon
from rewards.transcription import transcription_rate

PLAIN = "plain"
GOAL_GAIN = 0.20  # held-out image accuracy above plain text GRPO
GOAL_P = 0.01
GOAL_TEXT_LOSS = 0.02  # at most this much text accuracy given up
PLAIN_DESCRIPTION = ("GRPO on text prompts only (the trunk's grpo section); labels: the final state, through the "
                     "reward")


class _EvalPaths(Paths):
    def __init__(self, trunk: Paths, eval_root: Path):
        super().__init__(trunk.root, trunk.domain)
        self._eval_root = eval_root

    def eval_dir(self, stage: str) -> Path:
        return self._eval_root / stage


def _read(path: Path):
    return json.loads(path.read_text())


def _evaluation(root: Path, trunk: Paths, name: str) -> tuple[Paths, str]:
    """(paths whose eval_dir holds the stage, stage name) of a recipe's evaluation."""
    if name == "before":
        return trunk, "sft"
    if name == PLAIN:
        return trunk, "grpo"
    return _EvalPaths(trunk, root / "eval"), name


def paired_test(domain: str, before: dict, after: dict) -> dict:
    """Recipe against plain on the same test examples: McNemar (shell, right/wrong) or Wilcoxon (chess scores)."""
    if domain == "shell":
        right = {k: (v.get("accuracy") or 0.0) >= 1.0 for k, v in before.items()}
        test = mcnemar_exact(*paired_outcomes(right, {k: (v.get("accuracy") or 0.0) >= 1.0 for k, v in after.items()}))
        return {**test, "test": "McNemar exact (two-sided), paired by example"}
    return paired_wilcoxon(*paired_scores({k: v.get("accuracy") or 0.0 for k, v in before.items()},
                                          {k: v.get("accuracy") or 0.0 for k, v in after.items()}))


def _layers(root: Path, name: str) -> list[dict] | None:
    path = root / "representations" / name / "representations.json"
    return _read(path)["layers"] if path.is_file() else None


def build_summary(config: dict, transfer: dict, root: Path, trunk: Paths) -> dict:
    domain = config["domain"]
    keys = {m: f"{domain}-{m}" for m in ("text", "image")}
    names = ["before", PLAIN, *transfer["recipes"]]
    scores, entries = {}, {}
    for name in names:
        paths, stage = _evaluation(root, trunk, name)
        summary = _read(paths.eval_dir(stage) / "summary.json")
        entries[name] = {m: {**summary[key], "transcribed_actions": transcription_rate(
                             sample_responses(paths, stage, key, None), domain)} for m, key in keys.items()}
        scores[name] = {m: example_scores(paths, stage, key) for m, key in keys.items()}
    result = {
        "setting": {"domain": domain, "trained_modality": "text", "held_out": "image", "seed": config["seed"],
                    "test_examples": config["evaluation"]["limit"], "num_actions": config["data"]["num_actions"]},
        "before": {**entries["before"], "description": "the trunk's SFT warm-up on text (after the perception "
                                                       "warm-up), before any GRPO",
                   "representations": _layers(root, "sft")},
        "recipes": {},
    }
    plain = entries[PLAIN]
    for name in [PLAIN, *transfer["recipes"]]:
        recipe = transfer["recipes"].get(name, {})
        entry = {**entries[name], "description": recipe.get("description", PLAIN_DESCRIPTION if name == PLAIN else ""),
                 "data": recipe.get("data", "text prompts of the training trajectories, rewards from their final "
                                            "states" if name == PLAIN else "")}
        if name != PLAIN:
            image_test = paired_test(domain, scores[PLAIN]["image"], scores[name]["image"])
            text_test = paired_test(domain, scores[PLAIN]["text"], scores[name]["text"])
            gain = entry["image"]["accuracy"] - plain["image"]["accuracy"]
            text_change = entry["text"]["accuracy"] - plain["text"]["accuracy"]
            entry.update({
                "p_vs_plain": image_test["p_value"], "vs_plain": {"image": image_test, "text": text_test},
                "text_p_vs_plain": text_test["p_value"], "image_gain": gain, "text_change": text_change,
                "meets_goal": bool(gain >= GOAL_GAIN and image_test["p_value"] < GOAL_P
                                   and text_change >= -GOAL_TEXT_LOSS),
            })
        entry["representations"] = _layers(root, name)
        result["recipes"][name] = entry
    met = [name for name, entry in result["recipes"].items() if entry.get("meets_goal")]
    best = max((n for n in result["recipes"] if n != PLAIN),
               key=lambda n: result["recipes"][n]["image"]["accuracy"], default=None)
    baselines = _read(_evaluation(root, trunk, PLAIN)[0].eval_dir("grpo") / "summary.json").get("baselines", {})
    random = (baselines.get(keys["image"]) or {}).get("random", {}).get("accuracy")
    result["chance"] = random if random is not None else 1 / 3
    result["goal"] = {"image_gain": GOAL_GAIN, "p": GOAL_P, "max_text_loss": GOAL_TEXT_LOSS, "met_by": met,
                      "best_image_recipe": best}
    result["headline"] = headline(result)
    return result


def _pct(value) -> str:
    return "-" if value is None else f"{100 * value:.1f}"


def headline(summary: dict) -> str:
    plain = summary["recipes"][PLAIN]
    best = summary["goal"]["best_image_recipe"]
    line = (f"held-out image accuracy after plain text GRPO {_pct(plain['image']['accuracy'])}% "
            f"(text {_pct(plain['text']['accuracy'])}%)")
    if best:
        entry = summary["recipes"][best]
        line += (f"; best recipe {best}: image {_pct(entry['image']['accuracy'])}% "
                 f"({100 * entry['image_gain']:+.1f} points, p = {entry['p_vs_plain']:.2g}), text "
                 f"{_pct(entry['text']['accuracy'])}%")
    met = summary["goal"]["met_by"]
    return line + (f"; goal met by {', '.join(met)}" if met else "; goal not met")


def invalid_sentence(summary: dict) -> str:
    """How many image-prompt answers of each model do not parse: an accuracy below chance comes from these."""
    parts = [f"{name} {entry['image'].get('invalid_count', 0)}"
             for name, entry in [("before GRPO", summary["before"]), *summary["recipes"].items()]]
    count = summary["recipes"][PLAIN]["image"].get("count", 0)
    return f"Image-prompt answers that do not parse, of {count}: " + ", ".join(parts) + "."


def _cell(entry: dict) -> str:
    lower, upper = entry.get("accuracy_ci_lower"), entry.get("accuracy_ci_upper")
    if lower is None or upper is None:
        return _pct(entry["accuracy"])
    return f"{_pct(entry['accuracy'])} ± {100 * (upper - lower) / 2:.1f}"


def _read_cell(entry: dict) -> str:
    text, image = entry["text"].get("transcribed_actions"), entry["image"].get("transcribed_actions")
    return f"{_pct(text)} / {_pct(image)}"


def results_table(summary: dict) -> str:
    lines = ["| Recipe | Text (trained) | Image (held out) | Image vs plain | p (image) | Text vs plain | p (text) "
             "| Actions restated right, text / image |",
             "|---|---|---|---|---|---|---|---|",
             f"| before GRPO (warm-up) | {_cell(summary['before']['text'])} | {_cell(summary['before']['image'])} "
             f"| | | | | {_read_cell(summary['before'])} |"]
    for name, entry in summary["recipes"].items():
        if name == PLAIN:
            lines.append(f"| **{PLAIN}** text GRPO | {_cell(entry['text'])} | {_cell(entry['image'])} | | | | "
                         f"| {_read_cell(entry)} |")
            continue
        lines.append(f"| {name} | {_cell(entry['text'])} | {_cell(entry['image'])} | "
                     f"{100 * entry['image_gain']:+.1f} | {entry['p_vs_plain']:.2g} | "
                     f"{100 * entry['text_change']:+.1f} | {entry['text_p_vs_plain']:.2g} | {_read_cell(entry)} |")
    return "\n".join(lines)


def _rep_series(summary: dict, key: str, nested: str | None = None) -> dict[str, tuple[list, list]]:
    series = {}
    for name, layers in [("before GRPO", summary["before"]["representations"]),
                         *[(n, e["representations"]) for n, e in summary["recipes"].items()]]:
        if layers:
            values = [(layer[nested][key] if nested else layer[key]) for layer in layers]
            series[name] = ([layer["layer"] for layer in layers], values)
    return series


def cka_table(summary: dict) -> str:
    series = _rep_series(summary, "cka")
    if not series:
        return ""
    layers = next(iter(series.values()))[0]
    chance = summary["before"]["representations"]
    header = "| Layer | " + " | ".join(series) + " | chance (shuffled, before) |"
    lines = [header, "|" + "---|" * (len(series) + 2)]
    for i, layer in enumerate(layers):
        cells = [f"{values[i]:.3f}" for _, values in series.values()]
        shuffled = f"{chance[i]['cka_shuffled']:.3f}" if chance else "-"
        lines.append(f"| {layer} | " + " | ".join(cells) + f" | {shuffled} |")
    return "\n".join(lines)


def probe_table(summary: dict) -> str:
    series = _rep_series(summary, "probe_text_to_image")
    same = _rep_series(summary, "probe_text_to_text")
    if not series:
        return ""
    layers = next(iter(series.values()))[0]
    lines = ["| Layer | " + " | ".join(series) + " |", "|" + "---|" * (len(series) + 1)]
    for i, layer in enumerate(layers):
        cells = [f"{values[i]:.2f} ({same[name][1][i]:.2f})" for name, (_, values) in series.items()]
        lines.append(f"| {layer} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def accuracy_figure(path: Path, summary: dict) -> Path:
    plt = _pyplot()
    names = ["before", *summary["recipes"]]
    entries = [summary["before"], *summary["recipes"].values()]
    fig, ax = plt.subplots(figsize=(max(5.5, 1.1 * len(names) + 2), 3.6), dpi=150)
    for k, (modality, colour) in enumerate((("text", "C0"), ("image", "C1"))):
        xs = [i + (k - 0.5) * 0.38 for i in range(len(names))]
        ys = [100 * e[modality]["accuracy"] for e in entries]
        low, high = zip(*(interval_errors(e[modality], "accuracy") for e in entries))
        ax.bar(xs, ys, width=0.38, color=colour, yerr=[low, high], capsize=2,
               label=f"{modality} ({'trained' if modality == 'text' else 'held out'})")
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(["before GRPO" if n == "before" else n for n in names], rotation=20, ha="right", fontsize=7)
    ax.set(ylabel="accuracy (%)", ylim=(0, 105), title="Shell Game: text-trained recipes, text vs held-out image")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def layer_figure(path: Path, summary: dict, key: str, title: str, ylabel: str, chance_key: str | None) -> Path | None:
    plt = _pyplot()
    series = _rep_series(summary, key)
    if not series:
        return None
    fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=150)
    for i, (name, (xs, ys)) in enumerate(series.items()):
        ax.plot(xs, ys, marker="o", markersize=3, color=f"C{i}", label=name)
    if chance_key:
        chance = _rep_series(summary, chance_key)
        if "before GRPO" in chance:
            xs, ys = chance["before GRPO"]
            ax.plot(xs, ys, "k:", label="chance (before GRPO)")
    ax.set(title=title, xlabel="layer (0 = embeddings)", ylabel=ylabel, ylim=(0, 1.02))
    ax.set_xticks(next(iter(series.values()))[0])
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=6)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_transfer_report(config: dict, transfer: dict, root: Path, trunk: Paths, seconds: dict,
                          machine: dict | None = None) -> dict:
    summary = build_summary(config, transfer, root, trunk)
    load = os.getloadavg()
    summary["seconds"] = seconds
    summary["machine"] = machine
    summary["load_average"] = [round(x, 2) for x in load]
    figures = [accuracy_figure(root / "accuracy.png", summary),
               layer_figure(root / "cka_by_layer.png", summary, "cka",
                            "Linear CKA of text vs image prompts (action-span mean)", "linear CKA", "cka_shuffled"),
               layer_figure(root / "probe_transfer.png", summary, "probe_text_to_image",
                            "State probe trained on text, tested on image (action-span mean)",
                            "held-out accuracy", "probe_chance")]
    n, reps = config["evaluation"]["limit"], transfer["representations"]["limit"]
    lines = [
        "# Does text GRPO transfer to image actions? Recipes against plain text GRPO",
        "",
        "What was measured: a tiny random-weight Gemma 3 VLM (" + f"{config['model']['size']} size) is first taught to "
        "read single action images (the benchmark's perception prompt: one swap image -> its `x swap y` text), so "
        "that it perceives as a pretrained VLM does; then it gets an SFT warm-up on text demonstrations. From there "
        "each recipe trains; `plain` is GRPO on text prompts only. Every model is evaluated on the same "
        f"{n} test trajectories of {config['data']['num_actions']} swaps in both modalities (chain-of-thought "
        f"prompt, greedy decoding, seed {config['seed']}); ± is the half-width of the 95% Wilson interval; p is "
        "the paired test of a recipe against plain on the same examples (McNemar exact, two-sided).",
        "",
        results_table(summary),
        "",
        f"Random guessing scores {100 * summary['chance']:.1f}% (one shell in three, on these test rows): a recipe "
        "near it on images has recovered the answer format, not the tracking. " + invalid_sentence(summary),
        "",
        "Actions restated right: the share of actions that the answers write out correctly at their own step "
        "(the `x swap y` that opens each step of the warm-up's answer format), i.e. how well the model reads the "
        "actions in context, apart from tracking the ball through them.",
        "",
        f"Goal: held-out image accuracy at least {100 * GOAL_GAIN:.0f} points above plain text GRPO (p < {GOAL_P}) "
        f"with at most {100 * GOAL_TEXT_LOSS:.0f} points lost on text. "
        + (f"Met by: {', '.join(summary['goal']['met_by'])}." if summary["goal"]["met_by"] else "Not met."),
        "",
        "![accuracy](accuracy.png)",
        "",
        "## Recipes: what each trains on, and which labels it uses",
        "",
        "| Recipe | Training | Data and labels |", "|---|---|---|",
        *[f"| {name} | {entry['description']} | {entry['data']} |" for name, entry in summary["recipes"].items()],
        "",
        "## Representations: where text and image part",
        "",
        f"Hidden states of {reps} test trajectories, each as its text prompt and its image prompt, pooled per layer "
        "as the mean over the action span (`python -m evaluation represent`; per recipe in "
        "`representations/<recipe>/`, with the last-token pooling and PCA plots there). Linear CKA between the "
        "text and image matrices (rows paired by trajectory), before GRPO and after each recipe:",
        "",
        cka_table(summary),
        "",
        "A linear probe of the final ball position trained on text vectors and tested on image vectors of held-out "
        "trajectories (in brackets: tested on text):",
        "",
        probe_table(summary),
        "",
        *[f"![{figure.stem}]({figure.name})" for figure in figures[1:] if figure],
        "",
        "## Wall time (s)",
        "",
        "| Stage | Seconds |", "|---|---|",
        *[f"| {stage} | {value:.1f} |" for stage, value in seconds.items()],
        "",
        f"Load average at the end (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in load)} on {os.cpu_count()} cores. "
        f"The trunk's own report (warm-up curves, samples): [trunk/report.md](trunk/report.md).",
        "",
        *([probe_line(machine["start"], machine.get("end")), ""] if machine else []),
    ]
    (root / "report.md").write_text("\n".join(lines))
    return summary
