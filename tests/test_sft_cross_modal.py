"""The SFT warm-up's cross-modal options: per-trajectory modality mixing and self-distillation of the model's own
correct text answers into image prompts (targets: self_text)."""

import json

import pytest

from data_gen.loader import load_split
from data_gen.mixing import row_modality, trajectory_shows_images
from sft_warmup.dataset import build_sft_dataset, build_sft_examples, training_rows
from sft_warmup.demonstrations import make_demonstration
from sft_warmup.self_distill import RECORD_FILE, kept_answers, own_text_answers, read_records, write_records
from sft_warmup.train import main
from tests.oracles import shell_oracle

TINY_SHELL_TEXT = "configs/sft_shell_text_tiny.yaml"


def _images_in(example) -> int:
    return sum(part["type"] == "image" for message in example["prompt"] for part in message["content"])


def test_trajectory_mixing_is_a_seeded_whole_trajectory_draw():
    draws = [trajectory_shows_images(f"row-{i}", 0.3) for i in range(2000)]
    assert 0.26 < sum(draws) / len(draws) < 0.34
    assert draws == [trajectory_shows_images(f"row-{i}", 0.3) for i in range(2000)]
    assert not any(trajectory_shows_images(f"row-{i}", 0.0) for i in range(50))
    assert all(trajectory_shows_images(f"row-{i}", 1.0) for i in range(50))
    assert row_modality("x", "text", None, "action") == ("text", None)
    assert row_modality("x", "mixed", 0.5, "action") == ("mixed", 0.5)
    assert row_modality("x", "mixed", 0.5, "trajectory")[0] in ("text", "image")
    with pytest.raises(ValueError, match="mix_per"):
        row_modality("x", "mixed", 0.5, "episode")


def test_sft_examples_mixed_per_trajectory(shell_dataset_dir):
    dataset = build_sft_dataset("shell", dataset_path=str(shell_dataset_dir), num_actions=4, num_demonstrations=30,
                                modality="mixed", image_fraction=0.5, mix_per="trajectory", image_size=112)
    counts = [_images_in(example) for example in dataset]
    assert set(counts) == {0, 4}  # every trajectory all text or all images, both present
    for example, count in zip(dataset, counts):
        assert len(example["images"]) == count
        assert (count == 4) == trajectory_shows_images(example["example_id"], 0.5)


def _rows(shell_dataset_dir, count=12):
    return training_rows(load_split("shell", str(shell_dataset_dir), split="train", images=False), num_actions=4,
                         num_demonstrations=count)


def test_own_text_answers_keep_the_correct_ones_and_are_recorded(shell_dataset_dir, tmp_path, monkeypatch):
    import inference.generate

    rows = _rows(shell_dataset_dir)
    calls = []

    def answers(model, processor, prompts, **kwargs):  # a model right on even rows, wrong on odd ones
        calls.append(len(prompts))
        assert all(not prompt["images"] for prompt in prompts)  # the text prompts are what is decoded
        out = []
        for i, row in enumerate(rows[:len(prompts)]):
            good = make_demonstration(row, "shell")
            out.append(good if i % 2 == 0 else good.replace(f"FINAL ANSWER: {row['final_state']}",
                                                           f"FINAL ANSWER: {row['final_state'] % 3 + 1}"))
        return out

    monkeypatch.setattr(inference.generate, "generate_responses", answers)
    records = own_text_answers(None, None, rows, "shell", model_name="m", max_new_tokens=8, batch_size=4)
    assert [r["reward"] for r in records] == [1.0, 0.0] * 6
    kept = kept_answers(records)
    assert sorted(kept) == sorted(str(row["example_id"]) for row in rows[::2])
    write_records(str(tmp_path), records)
    assert read_records(str(tmp_path)) == records
    # records of the same rows and model are reused instead of decoding again; another model decodes again
    again = own_text_answers(None, None, rows, "shell", model_name="m", max_new_tokens=8, batch_size=4,
                             previous=read_records(str(tmp_path)))
    assert again == records and calls == [12]
    own_text_answers(None, None, rows, "shell", model_name="other", max_new_tokens=8, batch_size=4, previous=records)
    assert calls == [12, 12]
    own_text_answers(None, None, rows[:5], "shell", model_name="m", max_new_tokens=8, batch_size=4, previous=records)
    assert calls == [12, 12, 5]

    # the targets become the completions of the image prompts of the same trajectories
    dataset = build_sft_examples(load_split("shell", str(shell_dataset_dir), split="train", images=True), "shell",
                                 num_actions=4, num_demonstrations=12, modality="image", answers=kept)
    assert len(dataset) == 6
    for example in dataset:
        assert _images_in(example) == 4 and len(example["images"]) == 4
        assert example["completion"][0]["content"] == kept[example["example_id"]]


def test_own_text_answers_with_nothing_correct_is_an_error(shell_dataset_dir, tmp_path, monkeypatch):
    import inference.generate

    monkeypatch.setattr(inference.generate, "generate_responses", lambda m, p, prompts, **k: ["no idea"] * len(prompts))
    records = own_text_answers(None, None, _rows(shell_dataset_dir), "shell", model_name="m", max_new_tokens=8,
                               batch_size=4)
    with pytest.raises(ValueError, match="nothing to distil"):
        kept_answers(records)


@pytest.mark.parametrize("extra, message", [
    (["--targets", "self_text"], "set modality image or mixed"),
    (["--targets", "teacher"], "targets must be one of"),
    (["--mix_per", "trajectory"], "mix_per applies to modality mixed"),
    (["--modality", "mixed", "--image_fraction", "0.5", "--mix_per", "row"], "mix_per must be one of"),
])
def test_bad_cross_modal_options_are_one_error_line(extra, message, capsys, tmp_path):
    code = main(["--config", TINY_SHELL_TEXT, "--output_dir", str(tmp_path / "out"), *extra])
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert code == 2 and len(err) == 1 and message in err[0]
    assert not (tmp_path / "out").exists()




def _sft_argv(model_dir, data_dir, out, *extra):
    return ["--config", TINY_SHELL_TEXT, "--model_name_or_path", str(model_dir), "--dataset_path", str(data_dir),
            "--output_dir", str(out), "--num_actions", "3", "--num_demonstrations", "8", "--max_steps", "2",
            "--per_device_train_batch_size", "2", "--image_size", "112", "--stop_at_accuracy", "null", *extra]


@pytest.mark.slow
def test_self_distillation_stage_trains_on_image_prompts(tiny_gemma3_dir, shell_dataset_dir, tmp_path, monkeypatch):
    import inference.generate

    def right_on_text(model, processor, prompts, **kwargs):  # the random tiny model as if it tracked on text
        return [shell_oracle(prompt) for prompt in prompts]

    monkeypatch.setattr(inference.generate, "generate_responses", right_on_text)
    out = tmp_path / "distilled"
    assert main(_sft_argv(tiny_gemma3_dir, shell_dataset_dir, out, "--targets", "self_text",
                          "--modality", "image", "--self_text_max_new_tokens", "4")) == 0
    assert (out / "model.safetensors").is_file() and (out / RECORD_FILE).is_file()
    records = [json.loads(line) for line in (out / RECORD_FILE).read_text().splitlines()]
    assert len(records) == 8 and all(r["reward"] == 1.0 for r in records)


@pytest.mark.slow
def test_sft_trains_on_batches_mixed_per_trajectory(tiny_gemma3_dir, shell_dataset_dir, tmp_path):
    out = tmp_path / "mixed"
    assert main(_sft_argv(tiny_gemma3_dir, shell_dataset_dir, out, "--modality", "mixed", "--image_fraction", "0.5",
                          "--mix_per", "trajectory", "--max_steps", "4")) == 0
    state = json.loads((out / "trainer_state.json").read_text())
    assert state["global_step"] == 4 and all("loss" in e for e in state["log_history"] if "step" in e and "loss" in e)


@pytest.mark.slow
@pytest.mark.parametrize("trainable", ["vision", "language"])
def test_training_one_side_leaves_every_weight_of_the_other_as_it_was(trainable, tiny_gemma3_dir, shell_dataset_dir,
                                                                      tmp_path):
    from safetensors.torch import load_file

    from models.trainable import is_vision_parameter

    out = tmp_path / trainable
    assert main(_sft_argv(tiny_gemma3_dir, shell_dataset_dir, out, "--modality", "image", "--trainable", trainable,
                          "--learning_rate", "1e-2")) == 0
    before, after = load_file(tiny_gemma3_dir / "model.safetensors"), load_file(out / "model.safetensors")
    assert before.keys() == after.keys()
    trained = [k for k in before if is_vision_parameter(k) == (trainable == "vision")]
    kept = [k for k in before if k not in trained]
    assert trained and kept and any(not (before[k] == after[k]).all() for k in trained)
    assert all((before[k] == after[k]).all() for k in kept)


def test_trainable_vision_does_not_combine_with_lora(tiny_gemma3_dir, shell_dataset_dir, tmp_path, capsys):
    code = main(_sft_argv(tiny_gemma3_dir, shell_dataset_dir, tmp_path / "x", "--modality", "image",
                          "--trainable", "vision", "--use_peft", "true"))
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert code == 2 and len(errors) == 1 and "use_peft" in errors[0]


def test_unknown_trainable_side_is_a_one_line_error_before_anything_is_written(tiny_gemma3_dir, shell_dataset_dir,
                                                                                tmp_path, capsys):
    out = tmp_path / "x"
    code = main(_sft_argv(tiny_gemma3_dir, shell_dataset_dir, out, "--trainable", "text"))
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert code == 2 and len(errors) == 1 and "language" in errors[0] and not out.exists()
