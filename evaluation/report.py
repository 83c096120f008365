"""report.md: the run's numbers in the paper's table layout (Tables 6.4 to 6.7), published numbers beside them."""

from __future__ import annotations

from pathlib import Path

from evaluation.published import PUBLISHED_BASELINES, published_entry, published_model_name

STYLE_TITLES = {
    "zero-shot": "ZERO-SHOT",
    "few-shot": "FEW-SHOT (N=5)",
    "chain-of-thought": "CHAIN-OF-THOUGHT",
    "fen-trace": "FEN-TRACE",
    "cascaded": "CASCADED",
}
CHESS_STRONG = (("exact_match", "EXACT"), ("changed_square_accuracy", "CHANGED"), ("legal_board_rate", "LEGAL"))


def percent(entry: dict | None, metric: str = "accuracy") -> str:
    """`91.6 ± 0.3` from fractions (value and the half-width of its 95% interval); the value alone when it has
    no interval (too few examples), `-` when there is no value (absent, or no example to measure it on)."""
    if not entry or entry.get(metric) is None:
        return "-"
    value = 100 * entry[metric]
    half = entry.get(f"{metric}_pm")
    if half is None and f"{metric}_pm" not in entry:  # summaries written before the half-widths were stored
        lower, upper = entry.get(f"{metric}_ci_lower"), entry.get(f"{metric}_ci_upper")
        half = None if lower is None or upper is None else (upper - lower) / 2
    return f"{value:.1f}" if half is None else f"{value:.1f} ± {100 * half:.1f}"


def published_percent(entry: dict | None, metric: str = "accuracy") -> str:
    if not entry or metric not in entry:
        return "-"
    value, half = entry[metric]
    return f"{value:.1f}" if half is None else f"{value:.1f} ± {half:.1f}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * len(header)) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines + [""]


class ReportContext:
    def __init__(self, config: dict, summary: dict):
        self.config, self.summary = config, summary
        self.label = config.get("label") or config["model"]
        self.published_name = published_model_name(config["model"])
        self.settings = config["settings"]

    def key_for(self, domain, modality, style, num_actions) -> str | None:
        for key, s in self.settings.items():
            if (s["domain"], s["modality"], s["style"], s["num_actions"]) == (domain, modality, style, num_actions):
                return key
        return None

    def entry(self, domain, modality, style, num_actions) -> dict | None:
        key = self.key_for(domain, modality, style, num_actions)
        return self.summary.get(key) if key else None

    def baseline(self, domain, modality, num_actions) -> dict | None:
        for style in STYLE_TITLES:
            key = self.key_for(domain, modality, style, num_actions)
            if key and key in self.summary.get("baselines", {}):
                return self.summary["baselines"][key]
        return None

    def styles(self, domain: str, num_actions: int) -> list[str]:
        present = {s["style"] for s in self.settings.values() if s["domain"] == domain and s["num_actions"] == num_actions}
        return [style for style in STYLE_TITLES if style in present and style != "cascaded"]

    def modalities(self, domain: str, num_actions: int) -> list[str]:
        present = {s["modality"] for s in self.settings.values() if s["domain"] == domain and s["num_actions"] == num_actions}
        return [m for m in ("text", "image") if m in present]

    def published(self, domain, style, modality, num_actions):
        return published_entry(self.published_name, domain, style, modality, num_actions)


def _accuracy_table(ctx: ReportContext, domain: str, num_actions: int, title: str) -> list[str]:
    modalities, styles = ctx.modalities(domain, num_actions), ctx.styles(domain, num_actions)
    if not modalities or not styles:
        return []
    rows = [["**BASELINE**"] + [""] * len(modalities)]
    if domain == "chess":
        rows.append(["Game start"] + [percent((ctx.baseline(domain, m, num_actions) or {}).get("game_start")) for m in modalities])
    else:
        rows.append(["Random"] + [percent((ctx.baseline(domain, m, num_actions) or {}).get("random")) for m in modalities])
    if num_actions == 10:
        name = "Game start" if domain == "chess" else "Random"
        rows.append([f"{name} (published)"] + [published_percent(PUBLISHED_BASELINES.get((domain, m))) for m in modalities])
    for style in styles:
        rows.append([f"**{STYLE_TITLES[style]}**"] + [""] * len(modalities))
        rows.append([ctx.label] + [percent(ctx.entry(domain, m, style, num_actions)) for m in modalities])
        if any(ctx.published(domain, style, m, num_actions) for m in modalities):
            rows.append([f"{ctx.published_name} (published)"]
                        + [published_percent(ctx.published(domain, style, m, num_actions)) for m in modalities])
    return [f"### {title}", ""] + _table(["MODEL"] + [m.upper() for m in modalities], rows)


def _chess_strong_table(ctx: ReportContext, num_actions: int) -> list[str]:
    modalities, styles = ctx.modalities("chess", num_actions), ctx.styles("chess", num_actions)
    if not modalities or not styles:
        return []
    header = ["MODEL"] + [f"{m.upper()} {name}" for m in modalities for _, name in CHESS_STRONG]
    blank = [""] * (len(header) - 1)
    rows = [["**BASELINE**"] + blank]
    rows.append(["Game start"] + [percent((ctx.baseline("chess", m, num_actions) or {}).get("game_start"), metric)
                                  for m in modalities for metric, _ in CHESS_STRONG])
    if num_actions == 10:
        rows.append(["Game start (published)"] + [published_percent(PUBLISHED_BASELINES.get(("chess", m)), metric)
                                                  for m in modalities for metric, _ in CHESS_STRONG])
    for style in styles:
        rows.append([f"**{STYLE_TITLES[style]}**"] + blank)
        rows.append([ctx.label] + [percent(ctx.entry("chess", m, style, num_actions), metric)
                                   for m in modalities for metric, _ in CHESS_STRONG])
        if any(metric in (ctx.published("chess", style, m, num_actions) or {})
               for m in modalities for metric, _ in CHESS_STRONG):  # some models have only Table 6.4 numbers
            rows.append([f"{ctx.published_name} (published)"]
                        + [published_percent(ctx.published("chess", style, m, num_actions), metric)
                           for m in modalities for metric, _ in CHESS_STRONG])
    title = "Chess: exact FEN, changed squares, legal boards (Table 6.5 layout)"
    return [f"### {title}", ""] + _table(header, rows)


def _cascaded_table(ctx: ReportContext, domain: str, num_actions: int) -> list[str]:
    cascaded = ctx.entry(domain, "image", "cascaded", num_actions)
    if not cascaded:
        return []
    text = ctx.entry(domain, "text", "chain-of-thought", num_actions)
    image = ctx.entry(domain, "image", "chain-of-thought", num_actions)
    delta = "-"
    if image and cascaded.get("accuracy") is not None and image.get("accuracy") is not None:
        delta = f"{100 * (cascaded['accuracy'] - image['accuracy']):+.1f}"
    rows = [[ctx.label, percent(cascaded, "perception_accuracy"), percent(text), percent(image), percent(cascaded), delta]]
    pub = ctx.published(domain, "cascaded", "image", num_actions)
    if pub:
        pub_image = ctx.published(domain, "chain-of-thought", "image", num_actions)
        pub_delta = f"{pub['accuracy'][0] - pub_image['accuracy'][0]:+.1f}" if pub_image else "-"
        rows.append([f"{ctx.published_name} (published)", published_percent(pub, "perception_accuracy"),
                     published_percent(ctx.published(domain, "chain-of-thought", "text", num_actions)),
                     published_percent(pub_image), published_percent(pub), pub_delta])
    name = "Chess" if domain == "chess" else "Shell game"
    header = ["MODEL", "PERCEPTION", "TEXT", "IMAGE", "CASCADED", "Δ"]
    return [f"### {name}: perception and cascaded inference (Table 6.7 layout)", ""] + _table(header, rows)


def _all_settings_table(ctx: ReportContext) -> list[str]:
    rows = []
    for key, setting in ctx.settings.items():
        entry = ctx.summary.get(key)
        if not entry:
            continue
        extra = percent(entry, "perception_accuracy") if "perception_accuracy" in entry else "-"
        errors = entry.get("errors", entry.get("failed_count", 0))  # failed_count: summaries of older runs
        rows.append([f"`{key}`", setting["style"], str(setting["num_actions"]),
                     str(setting.get("max_new_tokens") or ctx.config.get("max_new_tokens") or "-"), percent(entry),
                     extra, str(entry.get("invalid_count", "-")), str(entry.get("truncated", "-")), str(errors),
                     str(entry.get("count", "-"))])
    header = ["SETTING", "PROMPT", "ACTIONS", "MAX NEW TOKENS", "ACCURACY", "PERCEPTION", "INVALID", "TRUNCATED",
              "ERRORS", "COUNT"]
    return ["## All settings", "", "TRUNCATED: responses cut by the token limit; ERRORS: failed requests "
            "(`--resume` retries them).", ""] + _table(header, rows)


def render_report(config: dict, summary: dict) -> str:
    ctx = ReportContext(config, summary)
    data = ", ".join(config.get("data") or []) or "official MET-Bench"
    lines = [
        f"# MET-Bench: {ctx.label}",
        "",
        f"Model `{config['model']}` ({config['backend']} backend); data: {data}, split `{config['split']}`, "
        f"limit {config['limit']}. Values are percentages ± the half-width of the 95% interval (a value alone: too "
        "few examples for an interval; `-`: no value, e.g. no changed square in any example).",
        "",
    ]
    if ctx.published_name:
        lines += [f"Published rows: the paper's numbers for {ctx.published_name} in the same setting (10 actions).", ""]
    lengths = sorted({s["num_actions"] for s in ctx.settings.values()})
    for num_actions in lengths:
        lines += [f"## {num_actions} action{'' if num_actions == 1 else 's'}", ""]
        lines += _accuracy_table(ctx, "chess", num_actions, "Chess: per-square accuracy (Table 6.4 layout)")
        lines += _chess_strong_table(ctx, num_actions)
        lines += _accuracy_table(ctx, "shell", num_actions, "Shell game: accuracy (Table 6.6 layout)")
        for domain in ("chess", "shell"):
            lines += _cascaded_table(ctx, domain, num_actions)
    lines += _all_settings_table(ctx)
    return "\n".join(lines).rstrip() + "\n"


def write_report(out_dir, config: dict, summary: dict) -> Path:
    path = Path(out_dir) / "report.md"
    path.write_text(render_report(config, summary), encoding="utf-8")
    return path
