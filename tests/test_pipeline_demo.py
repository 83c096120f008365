"""The demo pipeline end to end on a test-size model and a handful of examples, plus its paired statistics."""

import json

import pytest
import yaml
from scipy.stats import binomtest

from pipeline.config import ConfigError, validate
from pipeline.demo import main, run
from pipeline.stats import (
    board_transitions, mcnemar_exact, paired_mean_test, paired_outcomes, paired_scores, paired_wilcoxon)
from pipeline.table import DEFAULT_CONFIGS


def tiny_config(out_dir, model_dir) -> dict:
    return {
        "output_dir": str(out_dir), "seed": 0, "num_threads": 1, "domain": "shell", "trained_modality": "text",
        "data": {"train": 24, "validation": 4, "test": 6, "num_actions": 3, "image_size": 112},
        "model": {"family": "gemma3", "size": "test", "path": str(model_dir)},
        "evaluation": {"limit": 6, "modalities": ["text", "image"], "batch_size": 6, "max_new_tokens": 8,
                       "samples_per_stage": 2},
        "sft": {"num_demonstrations": 16, "demo_style": "track", "dtype": "float32", "max_steps": 2,
                "per_device_train_batch_size": 8, "learning_rate": 1e-3, "logging_steps": 1, "bf16": False,
                "use_cpu": True, "report_to": [], "disable_tqdm": True, "stop_at_accuracy": 1.0,
                "stop_check_every": 1, "stop_check_examples": 2, "stop_check_max_new_tokens": 8},
        "grpo": {"num_train_trajectories": 16, "dtype": "float32", "learning_rate": 1e-3, "max_steps": 3,
                 "per_device_train_batch_size": 8, "num_generations": 8, "beta": 0.0, "max_completion_length": 8,
                 "temperature": 1.0, "bf16": False, "use_cpu": True, "logging_steps": 1, "report_to": [],
                 "num_samples_to_save": 1, "eval_every_steps": 2, "eval_num_examples": 2,
                 "eval_modalities": ["text", "image"], "eval_max_new_tokens": 8, "eval_batch_size": 2,
                 "disable_tqdm": True},
    }


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory, tiny_gemma3_dir):
    out = tmp_path_factory.mktemp("demo") / "run"
    config = tiny_config(out, tiny_gemma3_dir)
    messages = []
    summary = run(validate(config), log=messages.append)
    return config, out, summary, messages


def test_demo_writes_the_report_folder(demo_run):
    _, out, _, _ = demo_run
    for name in ("summary.json", "report.md", "samples.md", "accuracy.png", "sft_loss.png",
                 "sft_validation_accuracy.png", "grpo_reward.png", "cross_modal_accuracy.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    report = (out / "report.md").read_text()
    assert "![accuracy](accuracy.png)" in report
    # two checks ran (every step of two) and none reached 100%, so the warm-up ran to its end
    assert "ran to the end without reaching its stop accuracy; last check at step 2" in report
    assert "+ GRPO text" in report and "Gemma 3 4B IT (base)" in report and "37.6 ± 4.2" in report
    assert report.count("\n| ") >= 9  # header, three stages, five paper rows
    # the setting's targets, each measured against the run's own figures (the toy run's accuracy after GRPO)
    targets = report.split("## Targets")[1].split("## Training curves")[0]
    accuracy = json.loads((out / "summary.json").read_text())["accuracy"]["grpo"]["shell-text"]
    assert f"| shell-text | accuracy after GRPO >= 95% | {accuracy:.1%} |" in targets
    assert "| shell-text | wall time <= 10 min |" in targets and " of 3 targets met" in targets


def test_summary_has_one_evaluation_per_stage(demo_run):
    config, out, summary, _ = demo_run
    saved = json.loads((out / "summary.json").read_text())
    assert saved == json.loads(json.dumps(summary))
    for stage in ("base", "sft", "grpo"):
        for key in ("shell-text", "shell-image"):
            entry = saved[stage][key]
            assert entry["count"] == config["evaluation"]["limit"]
            assert 0.0 <= entry["accuracy_ci_lower"] <= entry["accuracy"] <= entry["accuracy_ci_upper"] <= 1.0
            assert saved["accuracy"][stage][key] == entry["accuracy"]
    assert 0.0 <= saved["grpo_vs_sft_p"] <= 1.0
    # the wall-time record's shape: one entry per stage, and a total that is their sum
    stage_times = saved["seconds"]
    assert set(stage_times) == {"data", "model", "eval_base", "sft", "eval_sft", "grpo", "eval_grpo", "report", "total"}
    assert stage_times["total"] == pytest.approx(sum(v for k, v in stage_times.items() if k != "total"), abs=0.2)
    # the machine beside them: probed as the run began and before its report, at one thread and the run's count
    machine = saved["machine"]
    for when in ("start", "end"):
        assert machine[when]["threads"] == config["num_threads"]
        assert set(machine[when]["matmul_gflops"]) == {"1", str(config["num_threads"])}
        assert all(value > 0 for value in machine[when]["matmul_gflops"].values())
    assert "when the run began and" in (out / "report.md").read_text().split("## Wall time (s)")[1]


def test_rerun_skips_complete_stages(demo_run):
    config, out, summary, _ = demo_run
    messages = []
    again = run(validate(config), log=messages.append)
    skipped = [m for m in messages if "already complete" in m]
    assert len(skipped) == 7
    assert again["accuracy"] == summary["accuracy"]


def test_changed_grpo_settings_rerun_from_grpo(demo_run, tmp_path):
    config, out, _, _ = demo_run
    changed = json.loads(json.dumps(config))
    changed["grpo"]["learning_rate"] = 5e-4
    messages = []
    run(validate(changed), log=messages.append)
    running = [m.split(":")[0].split()[-1] for m in messages if m.endswith("running")]
    assert running == ["grpo", "eval_grpo", "report"]


def test_changed_evaluation_settings_only_reevaluate(demo_run):
    config, _, _, _ = demo_run
    changed = json.loads(json.dumps(config))
    changed["evaluation"]["samples_per_stage"] = 1
    run(validate(config), log=lambda message: None)  # back to the fixture's settings whatever ran before
    messages = []
    run(validate(changed), log=messages.append)
    running = [m.split(":")[0].split()[-1] for m in messages if m.endswith("running")]
    assert running == ["eval_base", "eval_sft", "eval_grpo", "report"]


def test_cli_bad_config_is_one_error_line(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"output_dir": str(tmp_path / "x"), "domain": "chess"}))
    assert main(["--config", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert main(["--config", str(tmp_path / "missing.yaml")]) == 2
    assert not (tmp_path / "x").exists()


def test_config_takes_every_tiny_size_and_names_them_when_refusing_another(tmp_path):
    config = tiny_config(tmp_path / "run", tmp_path / "model")
    for size in ("test", "demo", "demo-narrow"):
        config["model"]["size"] = size
        assert validate(config)["model"]["size"] == size
    config["model"]["size"] = "huge"
    with pytest.raises(ConfigError, match=r"^model\.size: one of test, demo, demo-narrow, got 'huge'$"):
        validate(config)


def test_config_rejects_paths_the_pipeline_owns(tmp_path):
    config = tiny_config(tmp_path / "run", tmp_path / "model")
    config["sft"]["output_dir"] = "elsewhere"
    with pytest.raises(ConfigError, match="sft.output_dir"):
        validate(config)
    config = tiny_config(tmp_path / "run", tmp_path / "model")
    config["evaluation"]["limit"] = 99
    with pytest.raises(ConfigError, match="evaluation.limit"):
        validate(config)


@pytest.mark.parametrize("section,key,value", [
    ("grpo", "reward_funcs", ["shell_binary"]), ("grpo", "reward_weights", [1.0]), ("grpo", "save_steps", 10),
    ("grpo", "save_strategy", "no"), ("grpo", "save_total_limit", 2), ("grpo", "save_only_model", False),
    ("sft", "save_strategy", "steps"), ("sft", "task", "perception"),
])
def test_config_refuses_training_keys_the_pipeline_owns(tmp_path, section, key, value):
    config = tiny_config(tmp_path / "run", tmp_path / "model")
    config[section][key] = value
    with pytest.raises(ConfigError, match=rf"^{section}\.{key}: set by the pipeline \(.+\); remove it from the recipe$"):
        validate(config)


def test_a_mixed_warm_up_reaches_the_sft_stage_only_and_nothing_else_is_refused(tmp_path):
    from pipeline.stages import Paths, grpo_config, sft_config

    config = tiny_config(tmp_path / "run", tmp_path / "model")
    config["sft"]["modality"] = "image"
    with pytest.raises(ConfigError, match=r"^sft\.modality: only mixed may be set here"):
        validate(config)
    config["sft"].update(modality="mixed", image_fraction=0.5, mix_per="trajectory")
    paths = Paths.of(validate(config))
    sft = sft_config(config, paths)
    assert (sft["modality"], sft["image_fraction"], sft["mix_per"]) == ("mixed", 0.5, "trajectory")
    assert grpo_config(config, paths)["modality"] == "text"  # GRPO still trains the recipe's trained modality
    config["grpo"]["modality"] = "mixed"
    with pytest.raises(ConfigError, match=r"^grpo\.modality: set by the pipeline"):
        validate(config)


def test_grpo_stage_config_honours_optim_and_takes_the_reward_from_the_domain(tmp_path):
    from pipeline.stages import Paths, grpo_config

    config = validate(tiny_config(tmp_path / "run", tmp_path / "model"))
    paths = Paths.of(config)
    stage = grpo_config(config, paths)
    assert stage["optim"] == "adafactor" and stage["reward_funcs"] == ["shell_binary"]
    assert stage["save_steps"] == config["grpo"]["max_steps"] and stage["num_generations"] == 8
    config["grpo"]["optim"] = "adamw_torch"
    assert grpo_config(config, paths)["optim"] == "adamw_torch"
    config["domain"] = "chess"
    chess = grpo_config(validate(config), Paths.of(config))
    assert chess["reward_funcs"] == ["chess_per_square"] and chess["domain"] == "chess"
    assert chess["dataset_path"].endswith("data/chess")


def test_config_checks_domain_modality_and_image_geometry(tmp_path):
    config = tiny_config(tmp_path / "run", tmp_path / "model")
    for key, value, message in (("domain", "minecraft", "domain: chess or shell"),
                                ("trained_modality", "mixed", "trained_modality: text or image")):
        bad = json.loads(json.dumps(config))
        bad[key] = value
        with pytest.raises(ConfigError, match=message):
            validate(bad)
    bad = json.loads(json.dumps(config))
    del bad["model"]["path"]
    bad["model"]["image_tokens"] = 10
    with pytest.raises(ConfigError, match="model.image_tokens / data.image_size: gemma3: 10 image tokens"):
        validate(bad)
    bad["model"]["image_tokens"] = 64
    assert validate(bad)["model"]["image_tokens"] == 64  # 8 x 8 patches of a 112 px image, one token each


def test_repo_demo_config_is_valid():
    from pipeline.config import load_config

    config = load_config("configs/demo.yaml")
    assert config["evaluation"]["limit"] == 500 and config["grpo"]["num_generations"] == 8


@pytest.mark.parametrize("recipe", DEFAULT_CONFIGS)
def test_every_training_stage_of_a_recipe_reaches_its_trainer_without_gradient_checkpointing(recipe, tmp_path):
    # TRL's configs turn checkpointing on when a stage does not say otherwise: on CPU it costs time, changes nothing
    from trl import GRPOConfig

    from pipeline.config import load_config
    from pipeline.stages import Paths, grpo_config, perception_config, sft_config

    config = load_config(recipe)
    config["output_dir"] = str(tmp_path / "run")
    paths = Paths.of(config)
    stages = [sft_config(config, paths), grpo_config(config, paths)]
    if config.get("perception"):
        stages.append(perception_config(config, paths))
    assert all(stage["gradient_checkpointing"] is False for stage in stages)
    assert GRPOConfig(output_dir=str(tmp_path), use_cpu=True, bf16=False).gradient_checkpointing is True


def test_mcnemar_worked_cases():
    # 10 fixed, 2 broken: p = 2 * P(X <= 2 | n=12, 1/2) = 2 * (1 + 12 + 66) / 4096
    before = [False] * 10 + [True] * 2 + [True] * 5
    after = [True] * 10 + [False] * 2 + [True] * 5
    result = mcnemar_exact(before, after)
    assert (result["gained"], result["lost"], result["count"]) == (10, 2, 17)
    assert result["p_value"] == pytest.approx(2 * 79 / 4096)
    assert mcnemar_exact(after, before)["p_value"] == pytest.approx(result["p_value"])
    # concordant pairs do not matter; no discordant pair means p = 1
    assert mcnemar_exact([True, False], [True, False])["p_value"] == 1.0
    # 6 vs 0: p = 2 / 64
    assert mcnemar_exact([False] * 6, [True] * 6)["p_value"] == pytest.approx(2 / 64)
    assert mcnemar_exact([False] * 30, [True] * 25 + [False] * 5)["p_value"] == pytest.approx(
        binomtest(25, 25, 0.5).pvalue)


def test_mcnemar_bad_input():
    with pytest.raises(ValueError, match="length"):
        mcnemar_exact([True], [True, False])
    with pytest.raises(ValueError, match="different examples"):
        paired_outcomes({"a": True}, {"b": True})
    assert paired_outcomes({"a": True, "b": False}, {"b": True, "a": True}) == ([True, False], [True, True])


def test_wilcoxon_worked_cases():
    from scipy.stats import wilcoxon

    before = [0.5, 0.5, 0.9, 0.7, 1.0, 0.2]
    after = [0.75, 0.5, 1.0, 0.6, 1.0, 0.6]
    result = paired_wilcoxon(before, after)
    assert (result["improved"], result["worsened"], result["count"]) == (3, 1, 6)
    assert result["mean_difference"] == pytest.approx(sum(a - b for b, a in zip(before, after)) / 6)
    # the zeros are dropped: the same p as scipy on the four non-zero differences
    expected = wilcoxon([0.25, 0.1, -0.1, 0.4], correction=False, method="approx").pvalue
    assert result["p_value"] == pytest.approx(expected)
    # ranks of |d|: 0.1 and 0.1 share 1.5, 0.25 is 3, 0.4 is 4; the one worse board holds a 1.5
    assert (result["positive_rank_sum"], result["negative_rank_sum"]) == (8.5, 1.5)
    assert paired_wilcoxon(before, after[::-1][::-1])["p_value"] == result["p_value"]
    assert paired_wilcoxon([0.3, 0.4], [0.3, 0.4])["p_value"] == 1.0  # no difference at all
    # 40 boards all better: far below 0.01; all worse: the same two-sided p
    up = paired_wilcoxon([0.5] * 40, [0.5 + 0.01 * (i + 1) for i in range(40)])
    down = paired_wilcoxon([0.5 + 0.01 * (i + 1) for i in range(40)], [0.5] * 40)
    assert up["p_value"] < 1e-6 and up["p_value"] == pytest.approx(down["p_value"])
    assert up["negative_rank_sum"] == down["positive_rank_sum"] == 0.0 and up["positive_rank_sum"] == 820.0
    with pytest.raises(ValueError, match="length"):
        paired_wilcoxon([0.1], [0.1, 0.2])


def test_mean_test_worked_cases():
    # five examples all 0.1 better: of the 32 sign patterns only all-plus and all-minus reach |mean| 0.1 (exact)
    assert paired_mean_test([0.5] * 5, [0.6] * 5)["p_value"] == pytest.approx(2 / 32)
    assert paired_mean_test([0.5, 0.7], [0.5, 0.7]) == {**paired_mean_test([0.5, 0.7], [0.5, 0.7]), "p_value": 1.0}
    # thirty invalid boards made good, seventy good boards two squares worse: the mean rises by 24.9 points,
    # which the mean test sees and the signed ranks do not (the losses are many and rank low)
    before, after = [0.0] * 30 + [1.0] * 70, [0.9] * 30 + [0.97] * 70
    mean = paired_mean_test(before, after)
    assert mean["mean_difference"] == pytest.approx(0.249) and mean["p_value"] < 0.001
    assert paired_wilcoxon(before, after)["p_value"] > 0.5
    assert paired_mean_test(before, after) == mean  # seeded: a rerun gives the same p
    with pytest.raises(ValueError, match="differ in length"):
        paired_mean_test([0.5], [0.5, 0.6])


def test_paired_scores_leave_out_unscored_examples():
    before, after = paired_scores({"a": 0.5, "b": None, "c": 1.0}, {"c": 0.5, "a": 1.0, "b": 0.25})
    assert (before, after) == ([0.5, 1.0], [1.0, 0.5])
    with pytest.raises(ValueError, match="different examples"):
        paired_scores({"a": 0.5}, {"b": 0.5})


def test_board_transitions_tell_mended_boards_from_better_ones():
    before = {"a": (False, 0.0), "b": (True, 0.9), "c": (True, 0.9), "d": (True, 1.0), "e": (False, 0.0),
              "f": (True, 0.5)}
    after = {"a": (True, 0.95), "b": (False, 0.0), "c": (True, 0.95), "d": (True, 0.98), "e": (False, 0.0),
             "f": (True, 0.5)}
    assert board_transitions(before, after) == {"made_valid": 1, "made_invalid": 1, "both_invalid": 1, "better": 1,
                                                "worse": 1, "same": 1, "count": 6}
    with pytest.raises(ValueError, match="different examples"):
        board_transitions({"a": (True, 1.0)}, {"b": (True, 1.0)})
    # with the moves each answer restates right, before and after: only boards accepted both times that moved count
    reads = {"a": (0, 3), "b": (3, 0), "c": (2, 3), "d": (3, 3), "e": (1, 2), "f": (3, 1)}
    assert board_transitions(before, after, reads)["reading"] == {"better": {"more": 1, "fewer": 0, "same": 0},
                                                                  "worse": {"more": 0, "fewer": 0, "same": 1}}
    reads["c"], reads["d"] = (3, 2), (3, 2)
    assert board_transitions(before, after, reads)["reading"] == {"better": {"more": 0, "fewer": 1, "same": 0},
                                                                  "worse": {"more": 0, "fewer": 1, "same": 0}}


def test_samples_show_the_examples_grpo_fixed(tmp_path):
    from pipeline.report import write_samples
    from pipeline.stages import Paths

    paths = Paths(tmp_path / "run")
    correct = {"sft": [True, False, False, True], "grpo": [True, True, False, True]}
    for stage in ("base", "sft", "grpo"):
        folder = paths.eval_dir(stage) / "responses"
        folder.mkdir(parents=True)
        lines = [json.dumps({"index": i, "example_id": f"ex{i}", "target": 2, "initial_state": 1,
                             "actions": ["1 swap 2"], "response": f"{stage} answer {i}",
                             "scores": {"accuracy": float(ok)}})
                 for i, ok in enumerate(correct.get(stage, [False] * 4))]
        (folder / "shell-text.jsonl").write_text("\n".join(lines) + "\n")
    text = write_samples(paths, "shell", ["text"], 3, "text").read_text()
    fixed = text.split("## Fixed by GRPO (text actions)")[1]
    assert "`ex1`" in fixed and "sft answer 1" in fixed and "grpo answer 1" in fixed
    assert "`ex0`" not in fixed and "`ex2`" not in fixed  # right before, or still wrong


def test_cli_overrides_seed_and_output_dir(tmp_path):
    from pipeline.config import load_config

    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(tiny_config(tmp_path / "run", tmp_path / "model")))
    config = load_config(path, {"seed": 3, "output_dir": str(tmp_path / "seed3"), "unset": None})
    assert config["seed"] == 3 and config["output_dir"] == str(tmp_path / "seed3")
    assert load_config(path, {"seed": None})["seed"] == 0
    with pytest.raises(ConfigError, match="seed"):
        load_config(path, {"seed": -1})
    assert main(["--config", str(path), "--seed", "x"]) == 2  # argparse's complaint, as one error line


def test_cli_sets_recipe_values_by_section_and_refuses_bad_ones_in_one_line(tmp_path, capsys):
    from pipeline.config import load_config

    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(tiny_config(tmp_path / "run", tmp_path / "model")))
    config = load_config(path, settings=["grpo.max_steps=7", "sft.learning_rate=2.0e-4", "evaluation.limit=6"])
    assert config["grpo"]["max_steps"] == 7 and config["sft"]["learning_rate"] == 2.0e-4
    assert config["evaluation"]["limit"] == 6 and yaml.safe_load(path.read_text())["grpo"]["max_steps"] != 7
    for setting, message in (("grpo.max_steps", "wants section.key=value"), ("grpo.=3", "wants section.key=value"),
                             ("seed.x=1", "seed is not a section"), ("grpo.max_steps=[1", "not a YAML value"),
                             ("domain=go", "domain")):
        with pytest.raises(ConfigError, match=message):
            load_config(path, settings=[setting])
    capsys.readouterr()
    assert main(["--config", str(path), "--set", "seed.x=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and not (tmp_path / "run").exists()


def test_perception_stage_runs_before_the_warm_up(tmp_path, tiny_gemma3_dir):
    config = tiny_config(tmp_path / "run", tiny_gemma3_dir)
    config["trained_modality"] = "image"
    config["perception"] = {"num_demonstrations": 6, "dtype": "float32", "max_steps": 2,
                            "per_device_train_batch_size": 3, "learning_rate": 1e-3, "logging_steps": 1,
                            "bf16": False, "use_cpu": True, "report_to": [], "disable_tqdm": True,
                            "stop_at_accuracy": 1.0, "stop_check_every": 1, "stop_check_examples": 2,
                            "stop_check_max_new_tokens": 6}
    messages = []
    summary = run(validate(config), log=messages.append)
    running = [m.split(":")[0].split()[-1] for m in messages if m.endswith("running")]
    assert running == ["data", "model", "eval_base", "perception", "sft", "eval_sft", "grpo", "eval_grpo", "report"]
    out = tmp_path / "run"
    perception = yaml.safe_load((out / "stage_configs" / "perception.yaml").read_text())
    assert perception["task"] == "perception" and perception["modality"] == "image"
    assert perception["model_name_or_path"] == str(out / "model")
    sft = yaml.safe_load((out / "stage_configs" / "sft.yaml").read_text())
    assert sft["task"] == "tracking" and sft["model_name_or_path"] == str(out / "perception")
    assert (out / "perception" / "config.json").is_file()
    checks = [json.loads(line) for line in (out / "perception" / "warmup_checks.jsonl").read_text().splitlines()]
    assert [c["step"] for c in checks] == [1, 2] and all(c["count"] == 2 for c in checks)
    report = (out / "report.md").read_text()
    assert "The perception warm-up (one action image -> its action text) ran to the end" in report
    assert "![perception_validation_accuracy](perception_validation_accuracy.png)" in report
    assert summary["setting"]["setting"] == "shell-image"
    # without the section again: the warm-up starts from the base model and reruns, the perception folder unused
    del config["perception"]
    messages = []
    run(validate(config), log=messages.append)
    running = [m.split(":")[0].split()[-1] for m in messages if m.endswith("running")]
    assert running == ["sft", "eval_sft", "grpo", "eval_grpo", "report"]


def test_trajectory_actions_generate_longer_games_than_the_prompts_use(tmp_path, tiny_gemma3_dir):
    from data_gen.loader import load_split
    from pipeline.stages import Paths, generate_data

    config = tiny_config(tmp_path / "run", tiny_gemma3_dir)
    config["data"].update(num_actions=2, trajectory_actions=5)
    config = validate(config)
    generate_data(config, Paths.of(config))
    rows = load_split("shell", str(Paths.of(config).data), "test", images=False)
    assert {len(row["actions"]) for row in rows} == {5}
    config["data"]["trajectory_actions"] = 1
    with pytest.raises(ConfigError, match="data.trajectory_actions: 1 is fewer than data.num_actions"):
        validate(config)


def test_the_report_says_how_many_actions_each_stage_read_right(tmp_path):
    from pipeline.report import actions_read_right, reading_line
    from pipeline.stages import Paths

    paths = Paths(tmp_path / "run")
    answers = {"base": ["", ""], "sft": ["e2e4 P: ...\ne7e5 p: ...", "d2d4 P: ...\ne7e6 p: ..."],
               "grpo": ["e2e4 P: ...\ne7e6 p: ...", "d2d4 P: ...\nd7d5 p: ..."]}
    for stage, responses in answers.items():
        folder = paths.eval_dir(stage) / "responses"
        folder.mkdir(parents=True)
        for modality in ("text", "image"):
            lines = [json.dumps({"index": i, "example_id": f"ex{i}", "target": "x", "initial_state": "y",
                                 "actions": actions, "response": response if modality == "image" else "",
                                 "scores": {"accuracy": 0.5}})
                     for i, (actions, response) in enumerate(zip([["e2e4", "e7e5"], ["d2d4", "d7d5"]], responses))]
            (folder / f"chess-{modality}.jsonl").write_text("\n".join(lines) + "\n")
    read = actions_read_right(paths, "chess", ["text", "image"])
    assert read["image"] == {"base": None, "sft": 0.75, "grpo": 0.75}
    assert read["text"] == {"base": None, "sft": None, "grpo": None}
    line = reading_line(read, "image")
    assert "image actions (trained) base -, warm-up 75.0%, GRPO 75.0%" in line and "text actions" not in line
    assert reading_line(read | {"image": read["text"]}, "image") is None
