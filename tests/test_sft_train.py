import glob

import pytest

from data_gen.loader import load_split
from data_gen.prompts import build_prompt
from data_gen.schema import select_prefixes
from evaluation.generate import generate_responses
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
    (["--generate_data_if_missing", "false", "--dataset_path", "no/such/folder"], "not found"),
])
def test_bad_input_is_one_error_line(extra, message, capsys, tmp_path):
    code = main(["--config", TINY_SHELL_TEXT, "--output_dir", str(tmp_path / "out"), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[-1].startswith("error: ") and message in err[-1]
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
