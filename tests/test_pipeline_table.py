"""The four recipes of `make table`, each run end to end at toy size, and the table built from them."""

import json

import pytest
import yaml

from pipeline.config import ConfigError, load_config, validate
from pipeline.table import DEFAULT_CONFIGS, SETTINGS, main, plan, run, seed_spread

# batches of 2: the chess image warm-up takes turns between whole batches of text and of image trajectories
# (modality_batches), and the 8 toy demonstrations hold 3 of one kind
TOY_SFT = {"num_demonstrations": 8, "max_steps": 2, "per_device_train_batch_size": 2, "stop_check_every": 1,
           "stop_check_examples": 2, "stop_check_max_new_tokens": 6, "logging_steps": 1, "disable_tqdm": True}
TOY_GRPO = {"num_train_trajectories": 8, "max_steps": 2, "per_device_train_batch_size": 8, "max_completion_length": 6,
            "eval_every_steps": 2, "eval_num_examples": 2, "eval_max_new_tokens": 6, "eval_batch_size": 2,
            "disable_tqdm": True, "num_samples_to_save": 1}


def toy(config: dict, out_dir) -> dict:
    """The recipe at toy size: the same stages, styles, model family and image geometry, tiny everything else."""
    config = json.loads(json.dumps(config))
    config.update(output_dir=str(out_dir), num_threads=1)
    config["data"].update(train=24, validation=4, test=4)
    config["model"]["size"] = "test"
    config["evaluation"].update(limit=4, batch_size=4, max_new_tokens=6, samples_per_stage=1)
    for section in ("sft", "perception"):
        if section in config:
            config[section].update(TOY_SFT)
            config[section].pop("num_train_epochs", None)
    config["grpo"].update(TOY_GRPO)
    return validate(config)


def test_each_setting_has_its_recipe():
    keys = [f"{load_config(path)['domain']}-{load_config(path)['trained_modality']}" for path in DEFAULT_CONFIGS]
    assert keys == list(SETTINGS)
    assert DEFAULT_CONFIGS[0] == "configs/demo.yaml"  # make demo's recipe is the shell-text setting
    for path in DEFAULT_CONFIGS:
        config = load_config(path)
        assert config["evaluation"]["limit"] == 500 and set(config["evaluation"]["modalities"]) == {"text", "image"}


@pytest.fixture(scope="module")
def table_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("table")
    paths = []
    for recipe in DEFAULT_CONFIGS:
        config = toy(load_config(recipe), root / "unused")
        path = root / "recipes" / recipe.split("/")[-1]
        path.parent.mkdir(exist_ok=True)
        path.write_text(yaml.safe_dump(config))
        paths.append(str(path))
    messages = []
    summary = run(paths, str(root / "table"), seeds=[0, 1], log=messages.append)
    return root / "table", paths, summary, messages


def test_table_runs_every_setting_and_writes_its_outputs(table_run):
    from pipeline.config import setting_key
    from pipeline.demo import stages_of

    out, paths, summary, _ = table_run
    configs = {setting_key(config): config for config in map(load_config, paths)}
    for name in ("report.md", "table.png", "summary.json"):
        assert (out / name).stat().st_size > 0
    saved = json.loads((out / "summary.json").read_text())
    assert [key for key in saved if key not in ("seeds", "targets")] == list(SETTINGS)
    for key in SETTINGS:
        domain, trained = key.split("-")
        entry = saved[key]
        assert entry["setting"]["setting"] == key and entry["setting"]["trained_modality"] == trained
        for stage in ("base", "sft", "grpo"):
            assert set(entry[stage]) >= {f"{domain}-text", f"{domain}-image"}
            if domain == "chess":
                metrics = entry[stage][f"chess-{trained}"]
                for name in ("accuracy", "changed_square_accuracy", "exact_board_match", "legal_board_rate",
                             "invalid_count"):
                    assert name in metrics
                start = entry[stage]["game_start_baseline"]
                assert start["count"] == 4 and 0.0 < start["accuracy"] < 1.0 and start["changed_square_accuracy"] == 0
        assert 0.0 <= entry["grpo_vs_sft_p"] <= 1.0
        assert ("grpo_vs_sft_p_changed" in entry) == (domain == "chess")
        if domain == "chess":  # every test board falls in exactly one of the transitions
            boards = entry["grpo_vs_sft_boards"]
            assert sum(v for k, v in boards.items() if k not in ("count", "setting", "reading")) == boards["count"] == 4
            # and every board that moved, by how it moved the reading of its moves
            assert {moved: sum(ways.values()) for moved, ways in boards["reading"].items()} == {
                "better": boards["better"], "worse": boards["worse"]}
        # every stage is recorded in the seconds (their values are bench/'s and the report's, not a test's)
        assert set(entry["seconds"]) == set(stages_of(configs[key])) | {"total"}
        setting_dir = out / key
        report = (setting_dir / "report.md").read_text()
        assert f"({key})" in report and f"trained on {trained} actions" in report
        assert ("rejected by the warm-up and accepted after GRPO" in report) == (domain == "chess")
        if domain == "chess":  # the signed ranks' lean, which Wilcoxon's p is about, beside the mean
            test = entry["grpo_vs_sft"]
            sums = f"rank sums {test['positive_rank_sum']:,.0f} better / {test['negative_rank_sum']:,.0f} worse"
            assert sums in report
        marker = json.loads((setting_dir / "stages" / "sft.json").read_text())
        assert marker["setting"] == key
        # the reward follows the domain
        grpo = yaml.safe_load((setting_dir / "stage_configs" / "grpo.yaml").read_text())
        assert grpo["reward_funcs"] == ["chess_per_square" if domain == "chess" else "shell_binary"]
        assert grpo["domain"] == domain and grpo["modality"] == trained
    seeds = saved["seeds"]
    assert seeds["setting"] == "shell-text" and set(seeds["runs"]) == {"0", "1"}
    assert seeds["runs"]["0"]["output_dir"] == str(out / "shell-text")
    assert seeds["runs"]["1"]["output_dir"] == str(out / "shell-text-seed1")
    assert seeds["spread"]["grpo"]["count"] == 2
    assert seeds["runs"]["1"]["machine"]["start"]["threads"] == configs["shell-text"]["num_threads"]
    # the targets are checked on every setting, the whole table's time and each seed
    checks = saved["targets"]["checks"]
    assert saved["targets"]["of"] == len(checks) and saved["targets"]["met"] == sum(c["met"] for c in checks)
    assert {c["setting"] for c in checks} == set(SETTINGS) | {"table", "shell-text seed 0", "shell-text seed 1"}
    # how the whole table's check sums the settings' totals is tested on fixed figures in test_pipeline_targets.py
    report = (out / "report.md").read_text()
    for text in ("**Shell Game, tiny models", "**Chess, tiny models", "92.2 ± 2.4", "97.1 ± 0.2", "Game start",
                 "McNemar", "Wilcoxon", "Transfer:", "shell-text over seeds", "![table](table.png)",
                 "| matmul probe, GFLOP/s at start / end |", "## Targets", f"of {len(checks)} targets met"):
        assert text in report, text


def test_table_rerun_skips_complete_settings(table_run):
    out, paths, summary, _ = table_run
    messages = []
    again = run(paths, str(out), seeds=[0, 1], log=messages.append)
    ran = [m for m in messages if m.endswith("running")]
    assert ran == [f"{key} stage report: running" for key in SETTINGS] + ["shell-text stage report: running"]
    assert again["chess-text"]["accuracy"] == summary["chess-text"]["accuracy"]


def test_seed_spread():
    entries = [{"accuracy": {"base": 0.0, "sft": s, "grpo": g}} for s, g in ((0.8, 0.9), (0.6, 1.0))]
    spread = seed_spread(entries)
    assert spread["grpo"]["mean"] == pytest.approx(0.95) and spread["grpo"]["min"] == 0.9
    assert spread["sft"]["std"] == pytest.approx(0.1414, abs=1e-4)
    assert seed_spread(entries[:1])["sft"]["std"] == 0.0


def test_the_seed_section_gives_a_spread_only_over_several_seeds():
    from pipeline.table_report import seeds_section

    entries = [{"accuracy": {"base": 0.0, "sft": s, "grpo": g}, "grpo_vs_sft_p": 0.001, "seconds": {"total": 9.0}}
               for s, g in ((0.8, 0.9), (0.6, 1.0))]
    one = "\n".join(seeds_section({"setting": "shell-text", "runs": {"0": entries[0]},
                                   "spread": seed_spread(entries[:1])}))
    two = "\n".join(seeds_section({"setting": "shell-text", "runs": dict(zip("01", entries)),
                                   "spread": seed_spread(entries)}))
    assert "mean ± sd" not in one and "1 seed;" in one and "| 0 | 0.0 | 80.0 | 90.0 |" in one
    assert "| mean ± sd | 0.0 ± 0.0 (min 0.0) | 70.0 ± 14.1 (min 60.0) | 95.0 ± 7.1 (min 90.0) |" in two
    assert "2 seeds; sd is the sample standard deviation" in two


def test_table_cli_checks_every_recipe_first(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**load_config(DEFAULT_CONFIGS[0]), "domain": "minecraft"}))
    assert main(["--configs", DEFAULT_CONFIGS[0], str(bad), "--output-dir", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "domain" in err[0]
    assert not (tmp_path / "t").exists()
    with pytest.raises(ConfigError, match="a second recipe for shell-text"):
        plan([DEFAULT_CONFIGS[0], DEFAULT_CONFIGS[0]], str(tmp_path / "t"), [])
    with pytest.raises(ConfigError, match="--seeds"):
        plan([DEFAULT_CONFIGS[2]], str(tmp_path / "t"), [1])


def test_a_mixed_warm_up_is_named_where_the_held_out_modality_is_reported():
    from pipeline.report import trained_sentence
    from pipeline.table_report import _row_label, transfer_sentence

    def entry(changed):
        return {"changed_square_accuracy": changed}

    summary = {"sft": {"chess-image": entry(0.7), "chess-text": entry(0.8)},
               "grpo": {"chess-image": entry(0.75), "chess-text": entry(0.8)}}
    plain = {"trained_modality": "image", "seed": 0, "sft": {}}
    mixed = {"trained_modality": "image", "seed": 0, "sft": {"modality": "mixed", "image_fraction": 0.5}}
    assert transfer_sentence({"chess-image": summary}, {"chess-image": plain}).startswith(
        "Transfer: GRPO's change over its own warm-up, trained vs held-out modality, is chess-image: +5.0 points "
        "trained vs +0.0 held out (changed squares).")
    assert "+0.0 held out (changed squares, its warm-up on both)." in transfer_sentence(
        {"chess-image": summary}, {"chess-image": mixed})
    assert trained_sentence(plain) == "The model is trained on **image** actions only; the other modality is held out (seed 0)."
    assert "text and image trajectories (50% image), so the other modality is held out of GRPO, not of the warm-up" \
        in trained_sentence(mixed)
    assert _row_label("sft", "image", True, True) == "+ perception and SFT warm-up, text and image"
    assert _row_label("sft", "image", True) == "+ perception and SFT warm-up, image"
