"""Length-grouped sampling of the SFT warm-up: the length column it reads, and the padding it saves."""

import pytest
from transformers import AutoProcessor

from sft_warmup.dataset import build_sft_dataset
from sft_warmup.lengths import with_lengths
from sft_warmup.train import main, parse_args, prepare

TINY_SHELL_TEXT = "configs/sft_shell_text_tiny.yaml"


def _mixed(shell_dataset_dir, count=24):
    return build_sft_dataset("shell", dataset_path=str(shell_dataset_dir), num_actions=4, num_demonstrations=count,
                             modality="mixed", image_fraction=0.5, mix_per="trajectory", image_size=112)


def test_lengths_are_the_processors_token_counts(tiny_gemma3_dir, shell_dataset_dir):
    processor = AutoProcessor.from_pretrained(tiny_gemma3_dir)
    dataset = with_lengths(_mixed(shell_dataset_dir), processor)
    assert {len(images) for images in dataset["images"]} == {0, 4}  # both modalities, or the test proves little
    for example in dataset:
        text = processor.apply_chat_template(example["prompt"] + example["completion"], tokenize=False)
        images = [example["images"]] if example["images"] else None
        expanded = processor(text=[text], images=images, return_tensors=None)["input_ids"][0]
        assert example["length"] == len(expanded)


def test_a_dataset_with_a_length_column_is_refused(tiny_gemma3_dir, shell_dataset_dir):
    processor = AutoProcessor.from_pretrained(tiny_gemma3_dir)
    dataset = with_lengths(_mixed(shell_dataset_dir, 8), processor)
    with pytest.raises(ValueError, match="already has a 'length' column"):
        with_lengths(dataset, processor)


def _batches(tiny_gemma3_dir, shell_dataset_dir, out, strategy):
    """(padded tokens, batches that mix text and image trajectories) of one epoch of 36 examples, 2 a batch."""
    argv = ["--config", TINY_SHELL_TEXT, "--model_name_or_path", str(tiny_gemma3_dir),
            "--dataset_path", str(shell_dataset_dir), "--output_dir", str(out), "--num_actions", "4",
            "--num_demonstrations", "36", "--per_device_train_batch_size", "2", "--image_size", "112",
            "--stop_at_accuracy", "null", "--modality", "mixed", "--image_fraction", "0.5",
            "--mix_per", "trajectory", "--train_sampling_strategy", strategy, "--remove_unused_columns", "false"]
    trainer, _, _ = prepare(*parse_args(argv))
    image_token = trainer.processing_class.tokenizer.image_token_id
    batches = list(trainer.get_train_dataloader())
    assert sum(len(batch["input_ids"]) for batch in batches) == len(trainer.train_dataset)  # each example once
    shows_images = [(batch["input_ids"] == image_token).any(dim=1) for batch in batches]
    mixed = sum(bool(flags.any() and not flags.all()) for flags in shows_images)
    return sum(batch["input_ids"].numel() for batch in batches), mixed


def test_grouping_by_length_gives_batches_of_one_modality(tiny_gemma3_dir, shell_dataset_dir, tmp_path):
    grouped, grouped_mixed = _batches(tiny_gemma3_dir, shell_dataset_dir, tmp_path / "grouped", "group_by_length")
    shuffled, shuffled_mixed = _batches(tiny_gemma3_dir, shell_dataset_dir, tmp_path / "shuffled", "random")
    # sorted within each mega-batch of 8 (transformers' LengthGroupedSampler), at most one batch of the 4 mixes
    assert grouped_mixed <= 5 < shuffled_mixed
    assert grouped < shuffled


def test_grouping_without_the_length_column_kept_is_one_error_line(capsys, tmp_path):
    code = main(["--config", TINY_SHELL_TEXT, "--output_dir", str(tmp_path / "out"),
                 "--train_sampling_strategy", "group_by_length"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert code == 2 and len(err) == 1 and "remove_unused_columns: false" in err[0]
    assert not (tmp_path / "out").exists()
