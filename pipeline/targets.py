"""What the miniature of Table 6.9 sets out to show, checked against the runs that `make table` wrote.

Each check is a dict: `setting`, `target` (in words), `kind` (`accuracy`, `above`, `p` or `seconds`), `value`
and `threshold` (fractions, a p-value or seconds), `met`. Accuracies come from the trained modality on the test
split; the held-out modality has no target (the paper found no transfer, and whether the tiny models transfer is
a finding, not a goal). Seconds are the stage
seconds the runs recorded on the machine they ran on (installation not counted), so a time check says what this
machine took, and `share` says how much of the limit it used: a run within two thirds of its limit
(`HEADROOM`) leaves room for a slower machine of the same kind.
"""

from __future__ import annotations

ACCURACY = {"shell-text": 0.95, "shell-image": 0.90}  # shell: exact-answer accuracy
CHANGED_SQUARES = 0.70  # chess: changed-square accuracy, and per-square accuracy above the game start
P_VALUE = 0.01  # GRPO against its own warm-up, paired on the same test examples of the trained modality
# shell-text is also `make demo`'s recipe, whose limit (10 minutes) is the stricter of its two
SECONDS = {"shell-text": 600, "shell-image": 900, "chess-text": 900, "chess-image": 900}
TABLE_SECONDS = 3600  # the whole table at the recipes' own seeds
SEED_ACCURACY = 0.90  # shell text after the whole pipeline, at every seed
HEADROOM = 2 / 3


def _check(setting: str, target: str, kind: str, value, threshold, met: bool, share: float | None = None) -> dict:
    check = {"setting": setting, "target": target, "kind": kind, "value": value, "threshold": threshold,
             "met": bool(met)}
    if share is not None:
        check["share"] = share
    return check


def _time_check(setting: str, seconds: float | None, limit: float, what: str) -> dict:
    if seconds is None:
        return _check(setting, what, "seconds", None, limit, False)
    return _check(setting, what, "seconds", seconds, limit, seconds <= limit, share=seconds / limit)


def _ranks_favour_grpo(summary: dict) -> bool:
    """Whether chess's signed-rank test leans GRPO's way: a significant p with more rank on the boards GRPO made
    worse is a significant loss, even where the mean rose by mending a few rejected boards. A record without the
    rank sums (written before they were) does not count as a gain."""
    from pipeline.stats import rank_lean

    return rank_lean(summary.get("grpo_vs_sft", {})) == "after"


def setting_checks(key: str, summary: dict) -> list[dict]:
    """The checks of one setting (`<domain>-<trained modality>`) from its demo summary."""
    domain = key.split("-", 1)[0]
    grpo = summary["accuracy"]["grpo"][key]
    sft = summary["accuracy"]["sft"].get(key)
    p = summary.get("grpo_vs_sft_p")
    checks = []
    if domain == "shell":
        threshold = ACCURACY[key]
        checks.append(_check(key, f"accuracy after GRPO >= {threshold:.0%}", "accuracy", grpo, threshold,
                             grpo is not None and grpo >= threshold))
    else:
        changed = summary["grpo"][key].get("changed_square_accuracy")
        start = summary["grpo"].get("game_start_baseline", {}).get("accuracy")
        checks.append(_check(key, f"changed-square accuracy after GRPO >= {CHANGED_SQUARES:.0%}", "accuracy", changed,
                             CHANGED_SQUARES, changed is not None and changed >= CHANGED_SQUARES))
        checks.append(_check(key, "per-square accuracy after GRPO above the game start", "above", grpo, start,
                             None not in (grpo, start) and grpo > start))
    test = "McNemar" if domain == "shell" else "Wilcoxon, per square"
    checks.append(_check(key, f"GRPO above its warm-up, p < {P_VALUE} ({test})", "p", p, P_VALUE,
                         None not in (p, grpo, sft) and p < P_VALUE and grpo > sft
                         and (domain == "shell" or _ranks_favour_grpo(summary))))  # McNemar: the accuracies' order
    limit = SECONDS[key]
    checks.append(_time_check(key, summary.get("seconds", {}).get("total"), limit,
                              f"wall time <= {limit // 60} min"))
    return checks


def seed_checks(seeds: dict) -> list[dict]:
    """Shell text at every seed of `seeds` (the table's `seeds` entry): the whole pipeline reaches SEED_ACCURACY."""
    setting = seeds["setting"]
    checks = []
    for seed, run in seeds["runs"].items():
        accuracy = run["accuracy"]["grpo"]
        checks.append(_check(f"{setting} seed {seed}", f"accuracy after GRPO >= {SEED_ACCURACY:.0%}", "accuracy",
                             accuracy, SEED_ACCURACY, accuracy is not None and accuracy >= SEED_ACCURACY))
    return checks


def table_checks(result: dict) -> list[dict]:
    """Every check of a `make table` summary: each setting's, the whole table's time, and the seeds'."""
    settings = {key: value for key, value in result.items() if key not in ("seeds", "targets")}
    checks = [check for key, summary in settings.items() for check in setting_checks(key, summary)]
    totals = [summary.get("seconds", {}).get("total") for summary in settings.values()]
    if set(SECONDS) <= set(settings):  # the whole table's limit is for all four settings
        total = None if None in totals else sum(totals)
        checks.append(_time_check("table", total, TABLE_SECONDS, f"the four settings <= {TABLE_SECONDS // 60} min"))
    if "seeds" in result:
        checks += seed_checks(result["seeds"])
    return checks


def _value(check: dict) -> str:
    value, threshold = check["value"], check["threshold"]
    if value is None:
        return "not measured"
    if check["kind"] == "p":
        return f"p = {value:.2g}"
    if check["kind"] == "seconds":
        return f"{value:,.0f} s ({check['share']:.0%} of the limit)"
    if check["kind"] == "above" and threshold is not None:
        return f"{value:.1%} (game start {threshold:.1%})"
    return f"{value:.1%}"


def targets_section(checks: list[dict]) -> list[str]:
    """report.md's section: one row per check, and a count of what is met."""
    lines = ["## Targets", "", "| Setting | Target | Measured | Met |", "|---|---|---|---|"]
    for check in checks:
        met = "yes" if check["met"] else "**no**"
        if check["met"] and check.get("share", 0) > HEADROOM:
            met = "yes, above two thirds of the limit"
        lines.append(f"| {check['setting']} | {check['target']} | {_value(check)} | {met} |")
    met = sum(check["met"] for check in checks)
    lines += ["", f"{met} of {len(checks)} targets met. Accuracies are on the trained modality's test split; "
              "seconds are this machine's, installation not counted (compare runs only where their matmul probes "
              "agree). The held-out modality has no target.", ""]
    return lines
