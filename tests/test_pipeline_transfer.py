"""`make transfer` at toy size: the trunk, every recipe kind, the paired tests, the representations and the report;
and the recipe file's checks."""

import json

import pytest
import yaml

from pipeline.config import ConfigError
from pipeline.transfer import load, main, recipe_order, run
from tests.test_pipeline_demo import tiny_config
from tests.oracles import shell_oracle

SFT_STAGE = {"dtype": "float32", "max_steps": 1, "per_device_train_batch_size": 4, "learning_rate": 1e-3,
             "logging_steps": 1, "bf16": False, "use_cpu": True, "report_to": [], "disable_tqdm": True}


def transfer_config(out_dir, model_dir) -> dict:
    config = tiny_config(out_dir, model_dir)
    config["grpo"].update(max_steps=1, cross_modal_eval=False)
    config["perception"] = {**SFT_STAGE, "num_demonstrations": 8}
    config["transfer"] = {
        "representations": {"limit": 6, "batch_size": 3},
        "recipes": {
            "alignment": {"description": "text GRPO + KL", "data": "text rewards, unlabelled image prompts",
                          "grpo": {"alignment_coef": 0.5}},
            "mixed_trajectories": {"grpo": {"modality": "mixed", "image_fraction": 0.5, "mix_per": "trajectory"}},
            "self_distillation": {"after": "plain",
                                  "sft": {**SFT_STAGE, "targets": "self_text", "modality": "image",
                                          "num_demonstrations": 6, "self_text_max_new_tokens": 8}},
        },
    }
    return config


def _write(tmp_path, config) -> str:
    path = tmp_path / "transfer.yaml"
    path.write_text(yaml.safe_dump(config))
    return str(path)




@pytest.fixture(scope="module")
def transfer_run(tmp_path_factory, tiny_gemma3_dir):
    import evaluation.backends  # noqa: F401  (binds the real generate_responses before the patch below)
    import inference.generate

    root = tmp_path_factory.mktemp("transfer")
    config = transfer_config(root / "out", tiny_gemma3_dir)
    path = _write(root, config)
    real = inference.generate.generate_responses

    def text_answers_right(model, processor, prompts, **kwargs):
        # The toy model has learnt nothing: the self-distillation stage decodes its text answers through here
        # (the evaluations hold their own reference to the real function), as if it tracked on text.
        if all(not p.get("images") and "Here are the moves played" in str(p["prompt"]) for p in prompts):
            return [shell_oracle(p) for p in prompts]
        return real(model, processor, prompts, **kwargs)

    patch = pytest.MonkeyPatch()
    patch.setattr(inference.generate, "generate_responses", text_answers_right)
    try:
        trunk, transfer, out = load(path)
        messages = []
        summary = run(trunk, transfer, out, log=messages.append)
    finally:
        patch.undo()
    return config, path, out, summary, messages


def test_summary_has_one_entry_per_recipe_in_the_evaluation_shape(transfer_run):
    config, _, out, summary, _ = transfer_run
    saved = json.loads((out / "summary.json").read_text())
    assert saved == json.loads(json.dumps(summary))
    assert list(saved["recipes"]) == ["plain", "alignment", "mixed_trajectories", "self_distillation"]
    for name, entry in saved["recipes"].items():
        for modality in ("text", "image"):
            assert entry[modality]["count"] == config["evaluation"]["limit"]
            assert 0.0 <= entry[modality]["accuracy"] <= 1.0 and "accuracy_ci_lower" in entry[modality]
        if name != "plain":
            assert 0.0 <= entry["p_vs_plain"] <= 1.0 and entry["vs_plain"]["image"]["count"] == 6
            assert entry["image_gain"] == pytest.approx(entry["image"]["accuracy"] -
                                                        saved["recipes"]["plain"]["image"]["accuracy"])
        layers = entry["representations"]
        assert [layer["layer"] for layer in layers] == [0, 1, 2] and all("cka" in layer for layer in layers)
    assert saved["before"]["representations"] and saved["recipes"]["alignment"]["data"].startswith("text rewards")
    assert saved["goal"]["image_gain"] == 0.20 and isinstance(saved["goal"]["met_by"], list)


def test_recipes_train_what_they_say(transfer_run):
    _, _, out, _, _ = transfer_run
    recipes = out / "recipes"
    alignment = yaml.safe_load((recipes / "alignment" / "stage_configs" / "grpo.yaml").read_text())
    assert alignment["alignment_coef"] == 0.5 and alignment["modality"] == "text"
    assert alignment["model_name_or_path"] == str(out / "trunk" / "sft")
    mixed = yaml.safe_load((recipes / "mixed_trajectories" / "stage_configs" / "grpo.yaml").read_text())
    assert (mixed["modality"], mixed["mix_per"], mixed["image_fraction"]) == ("mixed", "trajectory", 0.5)
    distilled = yaml.safe_load((recipes / "self_distillation" / "stage_configs" / "sft.yaml").read_text())
    assert distilled["model_name_or_path"] == str(out / "trunk" / "grpo")  # after plain
    assert (distilled["targets"], distilled["modality"]) == ("self_text", "image")
    records = (recipes / "self_distillation" / "sft" / "self_distillation.jsonl").read_text().splitlines()
    assert len(records) == 6 and all(json.loads(line)["reward"] == 1.0 for line in records)
    trainer_log = json.loads((recipes / "alignment" / "grpo" / "checkpoint-1" / "trainer_state.json").read_text())
    assert any("alignment/kl" in entry for entry in trainer_log["log_history"])


def test_report_and_figures(transfer_run):
    _, _, out, _, _ = transfer_run
    report = (out / "report.md").read_text()
    for text in ("| **plain** text GRPO |", "| self_distillation |", "Goal: held-out image accuracy",
                 "![accuracy](accuracy.png)", "![cka_by_layer](cka_by_layer.png)", "Data and labels",
                 "Load average at the end", "when the run began and"):
        assert text in report, text
    for name in ("accuracy.png", "cka_by_layer.png", "probe_transfer.png"):
        assert (out / name).stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["machine"]) == {"start", "end"}
    invalid = summary["recipes"]["plain"]["image"]["invalid_count"]
    assert f"do not parse, of {summary['recipes']['plain']['image']['count']}: before GRPO " in report
    assert f", plain {invalid}," in report  # the counts come from the evaluations, not a fixed sentence
    for name in ("sft", "plain", "alignment", "self_distillation"):
        assert (out / "representations" / name / "representations.json").is_file()


def test_rerun_skips_everything(transfer_run, tiny_gemma3_dir):
    _, path, out, summary, _ = transfer_run
    trunk, transfer, root = load(path)
    messages = []
    again = run(trunk, transfer, root, log=messages.append)
    ran = [m for m in messages if m.endswith(": running") and "stage report" not in m]  # the trunk rewrites its report
    assert ran == [] and again["recipes"].keys() == summary["recipes"].keys()
    # skipped stages keep their recorded seconds, and the total is their sum, not the skipping rerun's own time
    stages = {key: value for key, value in summary["seconds"].items() if key not in ("total", "trunk/report")}
    assert {key: again["seconds"][key] for key in stages} == stages
    assert again["seconds"]["total"] == pytest.approx(
        sum(value for key, value in again["seconds"].items() if key != "total"), abs=0.1)


def test_recipe_order_puts_a_recipe_after_the_one_it_starts_from():
    recipes = {"b": {"after": "a", "sft": {}}, "a": {"grpo": {}}, "c": {"sft": {}, "after": "plain"}}
    assert recipe_order(recipes) == ["a", "b", "c"]
    with pytest.raises(ConfigError, match="cycle"):
        recipe_order({"a": {"after": "b", "sft": {}}, "b": {"after": "a", "sft": {}}})


@pytest.mark.parametrize("change, message", [
    (lambda c: c.pop("transfer"), "transfer: a mapping"),
    (lambda c: c["transfer"]["recipes"].update(plain={"grpo": {}}), "recipes.plain"),
    (lambda c: c["transfer"]["recipes"]["alignment"]["grpo"].update(output_dir="x"), "alignment.grpo.output_dir"),
    (lambda c: c["transfer"]["recipes"]["alignment"]["grpo"].update(reward_funcs=["x"]), "reward_funcs"),
    (lambda c: c["transfer"]["recipes"]["self_distillation"].update(after="nobody"), "no recipe 'nobody'"),
    (lambda c: c["transfer"]["recipes"]["alignment"].update(extra=1), "alignment.extra: unknown key"),
    (lambda c: c["transfer"]["recipes"].update(empty={}), "at least one of"),
    (lambda c: c.pop("perception"), "perception: the transfer experiment"),
    (lambda c: c.update(trained_modality="image"), "trains on text"),
    (lambda c: c["transfer"]["representations"].update(limit=99), "more than data.test"),
])
def test_bad_recipe_files_are_one_line_errors(tmp_path, tiny_gemma3_dir, capsys, change, message):
    config = transfer_config(tmp_path / "out", tiny_gemma3_dir)
    change(config)
    assert main(["--config", _write(tmp_path, config)]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and message in errors[0]
    assert not (tmp_path / "out").exists()


def test_command_line_overrides_apply_to_the_trunk(tmp_path, tiny_gemma3_dir):
    path = _write(tmp_path, transfer_config(tmp_path / "out", tiny_gemma3_dir))
    trunk, _, root = load(path, output_dir=str(tmp_path / "elsewhere"), num_threads=2)
    assert root == tmp_path / "elsewhere" and trunk["output_dir"] == str(tmp_path / "elsewhere" / "trunk")
    assert trunk["num_threads"] == 2


def test_accuracy_figure_takes_bounds_that_miss_their_value_by_a_rounding_error(tmp_path):
    from pipeline.transfer_report import accuracy_figure

    perfect = {"accuracy": 1.0, "accuracy_ci_lower": 0.992, "accuracy_ci_upper": 0.9999999999999999}
    none = {"accuracy": 0.0, "accuracy_ci_lower": 4e-19, "accuracy_ci_upper": 0.0076}
    summary = {"before": {"text": perfect, "image": none}, "recipes": {"plain": {"text": perfect, "image": none}}}
    assert accuracy_figure(tmp_path / "accuracy.png", summary).stat().st_size > 0


def test_transcription_rate_reads_the_action_of_each_step_in_every_demonstration_style():
    from rewards.transcription import actions_restated_right, transcription_by_position, transcription_rate
    from sft_warmup.demonstrations import make_demonstration

    row = {"example_id": "e", "initial_state": 1, "actions": ["1 swap 2", "2 swap 3", "1 swap 3"],
           "states": [1, 2, 3, 1], "final_state": 1}
    for style in ("transcribe-then-track", "update", "numbered-update", "numbered-update-brief",
                  "numbered-update-restated"):
        answer = make_demonstration(row, "shell", style)
        assert transcription_rate([{"response": answer, "actions": row["actions"]}], "shell") == 1.0, style
        wrong = answer.replace("2 swap 3", "1 swap 2", 1)  # the second step restates the wrong swap
        assert transcription_rate([{"response": wrong, "actions": row["actions"]}], "shell") == 2 / 3, style
        records = [{"response": answer, "actions": row["actions"]}, {"response": wrong, "actions": row["actions"][:2]}]
        assert transcription_by_position(records, "shell") == [1.0, 0.5, 1.0], style
        assert actions_restated_right(wrong, row["actions"], "shell") == 2, style
        assert actions_restated_right(answer, row["actions"][:1], "shell") == 1, style
    track = make_demonstration(row, "shell", "track")  # restates no action
    assert transcription_rate([{"response": track, "actions": row["actions"]}], "shell") is None
    chess_row = {"example_id": "c", "initial_state": "rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR w KQkq - 0 1",
                 "actions": ["e2e4", "e7e5"],
                 "states": ["rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR w KQkq - 0 1",
                            "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1",
                            "rnbqkbnr/pppp1ppp/8/4p3/4P3/8/PPPP1PPP/RNBQKBNR w KQkq - 0 2"]}
    chess_row["final_state"] = chess_row["states"][-1]
    for style in ("transcribe-then-track", "update"):
        answer = make_demonstration(chess_row, "chess", style)
        assert transcription_rate([{"response": answer, "actions": chess_row["actions"]}], "chess") == 1.0, style
