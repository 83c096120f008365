"""Batches of one modality each, spread evenly through a mixed warm-up (sft.modality_batches)."""

import pytest

from sft_warmup.modality_batches import batch_order
from sft_warmup.train import main, parse_args, prepare

TINY_SHELL_TEXT = "configs/sft_shell_text_tiny.yaml"


def _kinds(order, is_image, batch_size):
    batches = [order[i:i + batch_size] for i in range(0, len(order), batch_size)]
    kinds = []
    for batch in batches:
        flags = {is_image[i] for i in batch}
        assert len(flags) == 1 and len(set(batch)) == batch_size  # one modality, no example twice
        kinds.append(flags.pop())
    return kinds


def test_batches_alternate_at_half_images_and_use_every_example_before_repeating():
    is_image = [i % 2 == 0 for i in range(40)]  # 20 image examples, 20 text
    order = batch_order(is_image, batch_size=5, batches=8, seed=0)
    kinds = _kinds(order, is_image, 5)
    assert all(kinds[k] != kinds[k + 1] for k in range(7))
    assert sorted(order) == list(range(40))  # 8 batches of 5 = one pass over each modality
    assert order == batch_order(is_image, batch_size=5, batches=8, seed=0)
    assert order != batch_order(is_image, batch_size=5, batches=8, seed=1)


def test_batch_kinds_follow_the_image_share_and_later_rounds_reshuffle():
    is_image = [i < 10 for i in range(40)]  # a quarter image examples
    order = batch_order(is_image, batch_size=4, batches=40, seed=3)
    kinds = _kinds(order, is_image, 4)
    assert sum(kinds) == 10
    assert all(sum(kinds[k:k + 4]) == 1 for k in range(0, 40, 4))  # one image batch in every four, spread
    image_batches = [order[k * 4:(k + 1) * 4] for k in range(40) if kinds[k]]
    assert image_batches[0] != image_batches[2]  # the image examples were used up and drawn again in a new order


def test_text_first_batches_lead_then_the_turns_begin():
    is_image = [i % 2 == 0 for i in range(80)]
    order = batch_order(is_image, batch_size=5, batches=10, seed=0, text_first=3)
    kinds = _kinds(order, is_image, 5)
    assert kinds[:3] == [False] * 3
    assert all(kinds[k] != kinds[k + 1] for k in range(3, 9))  # then one to one, as without a lead
    assert sum(kinds) == 3  # seven batches after the lead, taking turns from a text one
    assert batch_order(is_image, batch_size=5, batches=10, seed=0, text_first=0) == \
        batch_order(is_image, batch_size=5, batches=10, seed=0)


@pytest.mark.parametrize("text_first", [-1, 10])
def test_a_text_lead_outside_the_run_is_an_error(text_first):
    with pytest.raises(ValueError, match=f"text_first_batches must be at least 0 and under the run's 10 batches, "
                                         f"got {text_first}"):
        batch_order([True, False] * 20, batch_size=4, batches=10, seed=0, text_first=text_first)


def test_too_few_examples_of_a_modality_is_an_error():
    with pytest.raises(ValueError, match="at least one batch \\(4\\) of image examples, got 3"):
        batch_order([True] * 3 + [False] * 20, batch_size=4, batches=2, seed=0)


def _argv(tiny_gemma3_dir, shell_dataset_dir, out, *extra):
    return ["--config", TINY_SHELL_TEXT, "--model_name_or_path", str(tiny_gemma3_dir),
            "--dataset_path", str(shell_dataset_dir), "--output_dir", str(out), "--num_actions", "4",
            "--num_demonstrations", "24", "--per_device_train_batch_size", "3", "--image_size", "112",
            "--stop_at_accuracy", "null", "--modality", "mixed", "--image_fraction", "0.5",
            "--mix_per", "trajectory", *extra]


def test_the_trainer_reads_one_modality_a_batch_for_every_step(tiny_gemma3_dir, shell_dataset_dir, tmp_path):
    trainer, dataset, _ = prepare(*parse_args(_argv(tiny_gemma3_dir, shell_dataset_dir, tmp_path / "out",
                                                    "--max_steps", "6", "--modality_batches", "true")))
    image_token = trainer.processing_class.tokenizer.image_token_id
    batches = list(trainer.get_train_dataloader())
    assert len(batches) == 6 and len(dataset) == 18
    shows_images = [bool((batch["input_ids"] == image_token).any(dim=1).all()) for batch in batches]
    shows_none = [not (batch["input_ids"] == image_token).any() for batch in batches]
    assert all(a or b for a, b in zip(shows_images, shows_none))  # every batch one modality
    assert sum(shows_images) == 3 and shows_images[0] != shows_images[1]


def test_the_trainer_reads_the_text_lead_first(tiny_gemma3_dir, shell_dataset_dir, tmp_path):
    trainer, _, _ = prepare(*parse_args(_argv(tiny_gemma3_dir, shell_dataset_dir, tmp_path / "out",
                                              "--max_steps", "6", "--modality_batches", "true",
                                              "--text_first_batches", "2")))
    image_token = trainer.processing_class.tokenizer.image_token_id
    shows_images = [bool((batch["input_ids"] == image_token).any()) for batch in trainer.get_train_dataloader()]
    assert shows_images[:2] == [False, False] and sum(shows_images) == 2


@pytest.mark.parametrize("extra, message", [
    (["--max_steps", "-1"], "set max_steps"),
    (["--max_steps", "4", "--train_sampling_strategy", "group_by_length", "--remove_unused_columns", "false"],
     "leave train_sampling_strategy unset"),
    (["--max_steps", "4", "--mix_per", "action"], "mix_per trajectory"),
    (["--max_steps", "4", "--text_first_batches", "4"], "under the run's 4 batches, got 4"),
    (["--max_steps", "4", "--text_first_batches", "-1"], "at least 0 and under the run's 4 batches, got -1"),
])
def test_modality_batches_misconfigured_is_one_error_line(tiny_gemma3_dir, shell_dataset_dir, tmp_path, capsys,
                                                           extra, message):
    code = main(_argv(tiny_gemma3_dir, shell_dataset_dir, tmp_path / "out", "--modality_batches", "true", *extra))
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert code == 2 and len(err) == 1 and message in err[0]
    assert not (tmp_path / "out").exists()


def test_a_text_lead_without_modality_batches_is_one_error_line(tiny_gemma3_dir, shell_dataset_dir, tmp_path, capsys):
    code = main(_argv(tiny_gemma3_dir, shell_dataset_dir, tmp_path / "out", "--max_steps", "4",
                      "--text_first_batches", "2"))
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert code == 2 and len(err) == 1 and "set modality_batches: true" in err[0]
    assert not (tmp_path / "out").exists()
