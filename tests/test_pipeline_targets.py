"""The miniature's targets checked against summaries: every threshold, strictness at the boundary, and the report."""

import pytest

from pipeline.targets import HEADROOM, SECONDS, TABLE_SECONDS, setting_checks, table_checks, targets_section


def shell(key="shell-text", sft=0.9, grpo=0.99, p=1e-5, total=300.0) -> dict:
    return {"accuracy": {"sft": {key: sft}, "grpo": {key: grpo}}, "grpo_vs_sft_p": p, "seconds": {"total": total}}


def chess(key="chess-text", sft=0.85, grpo=0.92, changed=0.8, start=0.9088, p=1e-4, total=700.0,
          ranks=(900.0, 300.0)) -> dict:
    wilcoxon = {"improved": 40, "worsened": 20, "positive_rank_sum": ranks[0], "negative_rank_sum": ranks[1]}
    return {"accuracy": {"sft": {key: sft}, "grpo": {key: grpo}}, "grpo_vs_sft_p": p, "seconds": {"total": total},
            "grpo_vs_sft": wilcoxon,
            "grpo": {key: {"accuracy": grpo, "changed_square_accuracy": changed},
                     "game_start_baseline": {"accuracy": start}}}


def met(checks) -> dict:
    return {check["target"]: check["met"] for check in checks}


def test_a_setting_that_meets_every_target():
    assert all(met(setting_checks("shell-text", shell())).values())
    assert all(met(setting_checks("chess-image", chess("chess-image"))).values())


@pytest.mark.parametrize("summary, failed", [
    (shell(grpo=0.949), "accuracy after GRPO >= 95%"),
    (shell(p=0.01), "GRPO above its warm-up, p < 0.01 (McNemar)"),  # p < 0.01, not <=
    (shell(sft=0.995, grpo=0.95, p=1e-3), "GRPO above its warm-up, p < 0.01 (McNemar)"),  # significant, but a loss
    (shell(total=601.0), "wall time <= 10 min"),  # make demo's recipe: 10 minutes, not the table's 15
])
def test_each_shell_text_target_fails_on_its_own(summary, failed):
    result = met(setting_checks("shell-text", summary))
    assert [target for target, ok in result.items() if not ok] == [failed]


@pytest.mark.parametrize("summary, failed", [
    (chess(changed=0.699), "changed-square accuracy after GRPO >= 70%"),
    (chess(grpo=0.9088), "per-square accuracy after GRPO above the game start"),  # above, not equal
    (chess(p=0.02), "GRPO above its warm-up, p < 0.01 (Wilcoxon, per square)"),
    # the mean rose (a few rejected boards mended) but the signed ranks lean to the boards made worse: a loss
    (chess(ranks=(300.0, 900.0)), "GRPO above its warm-up, p < 0.01 (Wilcoxon, per square)"),
    (chess(total=901.0), "wall time <= 15 min"),
])
def test_each_chess_target_fails_on_its_own(summary, failed):
    result = met(setting_checks("chess-text", summary))
    assert [target for target, ok in result.items() if not ok] == [failed]


def test_shell_image_has_its_own_accuracy_threshold_and_time_limit():
    result = met(setting_checks("shell-image", shell("shell-image", grpo=0.91, total=899.0)))
    assert result == {"accuracy after GRPO >= 90%": True, "GRPO above its warm-up, p < 0.01 (McNemar)": True,
                      "wall time <= 15 min": True}


def test_missing_seconds_or_metrics_are_not_met():
    summary = shell()
    del summary["seconds"]
    time = next(c for c in setting_checks("shell-text", summary) if c["kind"] == "seconds")
    assert time["value"] is None and not time["met"]
    no_start = chess(start=None)
    assert not met(setting_checks("chess-text", no_start))["per-square accuracy after GRPO above the game start"]
    no_direction = chess()
    del no_direction["grpo_vs_sft"]["positive_rank_sum"]  # a summary from before the rank sums were recorded
    wilcoxon = "GRPO above its warm-up, p < 0.01 (Wilcoxon, per square)"
    assert not met(setting_checks("chess-text", no_direction))[wilcoxon]
    no_warmup = shell(sft=None)
    assert not met(setting_checks("shell-text", no_warmup))["GRPO above its warm-up, p < 0.01 (McNemar)"]
    seeds = {"setting": "shell-text", "runs": {"0": {"accuracy": {"grpo": None}}}}
    assert not table_checks({"seeds": seeds})[0]["met"]


def test_the_whole_table_is_timed_only_with_all_four_settings_and_seeds_are_checked_each():
    result = {"shell-text": shell(total=500.0), "shell-image": shell("shell-image", total=800.0),
              "chess-text": chess(total=700.0), "chess-image": chess("chess-image", total=1700.0),
              "seeds": {"setting": "shell-text", "runs": {"0": {"accuracy": {"grpo": 0.99}},
                                                          "1": {"accuracy": {"grpo": 0.89}}}}}
    checks = table_checks(result)
    table = next(c for c in checks if c["setting"] == "table")
    assert table["value"] == 3700.0 and table["threshold"] == TABLE_SECONDS and not table["met"]
    assert table["share"] == pytest.approx(3700 / 3600)
    seeds = {c["setting"]: c["met"] for c in checks if "seed" in c["setting"]}
    assert seeds == {"shell-text seed 0": True, "shell-text seed 1": False}
    assert not met(c for c in checks if c["setting"] == "chess-image")["wall time <= 15 min"]
    partial = {key: value for key, value in result.items() if key != "chess-image"}
    assert "table" not in {c["setting"] for c in table_checks(partial)}


def test_the_report_section_names_what_is_not_met_and_what_lacks_headroom():
    checks = (setting_checks("shell-text", shell(total=SECONDS["shell-text"] * HEADROOM + 1))
              + setting_checks("chess-text", chess(changed=0.5)))
    lines = "\n".join(targets_section(checks))
    assert ("| shell-text | wall time <= 10 min | 401 s (67% of the limit) | yes, above two thirds of the limit |"
            in lines)
    assert "| chess-text | changed-square accuracy after GRPO >= 70% | 50.0% | **no** |" in lines
    assert "90.9% (game start 90.9%)" not in lines and "92.0% (game start 90.9%)" in lines
    assert f"{len(checks) - 1} of {len(checks)} targets met" in lines
