import glob

import pytest

from data_gen.loader import load_split
from data_gen.prompts import build_prompt
from data_gen.schema import select_prefixes
from inference.generate import generate_responses
from models.loading import load_model_and_processor
from rewards.scoring import score_example
from sft_warmup.dataset import build_sft_dataset
from sft_warmup.train import main, parse_args

TINY_SHELL_TEXT = "configs/sft_shell_text_tiny.yaml"


@pytest.mark.parametrize("path", sorted(glob.glob("configs/sft_*.yaml")))
def test_every_sft_config_parses(path):
    script_args, training_args, model_args = parse_args(["--config", path])
    assert script_args.num_demonstrations >= 1 and training_args.output_dir
    assert not training_args.bf16 or __import__("torch").cuda.is_available()
    if "gemma3_4b" in path:
        assert model_args.model_name_or_path == "google/gemma-3-4b-it" and script_args.num_demonstrations == 1000


@pytest.mark.parametrize("extra,message", [
    (["--domain", "minecraft"], "domain must be one of"),
    (["--demo_style", "steps"], "demo_style must be one of"),
    (["--modality", "mixed"], "image_fraction"),
    (["--generate_data_if_missing", "false", "--dataset_path", "no/such/folder"], "no dataset at no/such/folder"),
    (["--max_steps", "many"], "--max_steps"),
    (["--no_such_field", "1"], "--no_such_field"),
    (["--config", "no/such/config.yaml"], "no/such/config.yaml"),
])
def test_bad_input_is_one_error_line(extra, message, capsys, tmp_path):
    """One `error:` line (exit code 2), nothing written."""
    code = main(["--config", TINY_SHELL_TEXT, "--output_dir", str(tmp_path / "out"), *extra])
    err = [line for line in capsys.readouterr().err.strip().splitlines() if "Warning" not in line
           and not line.startswith("  warnings.warn")]
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("split", ["validation", "test"])
def test_demonstrations_never_come_from_held_out_splits(split):
    with pytest.raises(ValueError, match="train split only"):
        build_sft_dataset("shell", dataset_path="unused", split=split)


@pytest.mark.slow
def test_tiny_warm_up_gives_parseable_answers(tmp_path):
    """Done-when of the warm-up: greedy answers of the warmed-up tiny model parse on >= 95% of held-out prompts."""
    data, out = tmp_path / "data", tmp_path / "sft"
    code = main(["--config", TINY_SHELL_TEXT, "--dataset_path", str(data), "--output_dir", str(out),
                 "--tiny_model_dir", str(tmp_path / "tiny")])
    assert code == 0
    assert (out / "config.json").is_file() and (out / "model.safetensors").is_file()
    rows = select_prefixes(load_split("shell", str(data), "test", images=False), 5, 40)
    prompts = [build_prompt(row, "shell") for row in rows]
    model, processor = load_model_and_processor(str(out))
    responses = generate_responses(model, processor, prompts, max_new_tokens=120, progress=False)
    valid = [score_example("shell", text, row["final_state"])["valid"] for text, row in zip(responses, rows)]
    assert sum(valid) / len(valid) >= 0.95


@pytest.mark.slow
def test_accelerate_launch_with_lora_from_nothing_prepared(tmp_path):
    """`accelerate launch sft_warmup/train.py` from a clean state: the data and the tiny model are built first."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    data, tiny, out = tmp_path / "data", tmp_path / "tiny", tmp_path / "out"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1", "TOKENIZERS_PARALLELISM": "false"}
    result = subprocess.run(
        [sys.executable, "-m", "accelerate.commands.launch", "--cpu", "--num_processes", "1", "--num_machines", "1",
         "--mixed_precision", "no", "--dynamo_backend", "no", str(root / "sft_warmup" / "train.py"),
         "--config", TINY_SHELL_TEXT, "--max_steps", "2", "--dataset_path", str(data), "--tiny_model_dir", str(tiny),
         "--output_dir", str(out), "--use_peft", "true", "--lora_r", "4", "--lora_alpha", "8"],
        cwd=root, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    assert (data / "data_gen.json").is_file() and (tiny / "config.json").is_file()
    assert (out / "adapter" / "adapter_config.json").is_file()
    info = __import__("json").loads((out / "run_info.json").read_text())
    assert info["config"]["script"]["dataset_path"] == str(data) and info["dataset_fingerprint"]
    assert info["config"]["training"]["max_steps"] == 2 and info["config"]["model"]["use_peft"] is True
    assert info["config"]["model"]["model_name_or_path"] == str(tiny)
    model, _ = load_model_and_processor(str(out))  # a full model with the adapter folded in
    assert not hasattr(model, "peft_config")


def test_loss_is_on_the_assistant_turn_only(tiny_gemma3_dir, tmp_path):
    """SFTTrainer takes the prompt-completion rows (images included) and masks every prompt token out of the loss."""
    from trl import SFTConfig, SFTTrainer

    from sft_warmup.dataset import build_sft_examples
    from tests.test_prompts import shell_row

    rows = [shell_row(3, example_id="a"), shell_row(3, example_id="bb", start=1)]
    dataset = build_sft_examples(rows, "shell", num_actions=3, num_demonstrations=None, modality="image")
    _, training_args, _ = parse_args(["--config", TINY_SHELL_TEXT, "--output_dir", str(tmp_path),
                                      "--per_device_train_batch_size", "2", "--use_cpu", "true"])
    model, processor = load_model_and_processor(str(tiny_gemma3_dir))
    trainer = SFTTrainer(model=model, args=training_args, train_dataset=dataset, processing_class=processor)
    batch = next(iter(trainer.get_train_dataloader()))
    assert batch["pixel_values"].shape[0] == 6  # three action images per example
    for labels, ids in zip(batch["labels"], batch["input_ids"]):
        trained = processor.tokenizer.decode(ids[labels != -100]).strip()
        completion = next(ex["completion"][0]["content"] for ex in dataset
                          if processor.tokenizer.decode(ids).find(ex["completion"][0]["content"]) >= 0)
        assert trained.startswith(completion)
        assert trained[len(completion):].strip() in ("", processor.tokenizer.decode(ids[-2:]).strip(),
                                                     "<end_of_turn>")  # the turn's end marker, nothing else
        assert "<start_of_turn>user" in processor.tokenizer.decode(ids[labels == -100])


def test_unknown_yaml_key_is_one_error_line(capsys, tmp_path):
    config = tmp_path / "config.yaml"
    config.write_text(open(TINY_SHELL_TEXT).read() + "learning_rat: 1.0e-5\n")
    assert main(["--config", str(config), "--output_dir", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: ") and "learning_rat" in err[-1]
    assert not (tmp_path / "out").exists()
