"""grpo/train.py start-up checks: one `error: <field>: ...` line and exit code 2, nothing trained."""

import glob
import json
import os

import pytest

from grpo import train

TINY = os.path.join(os.path.dirname(__file__), "..", "configs", "grpo_shell_text_tiny.yaml")


def _fails(capsys, *argv):
    assert train.main(list(argv)) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    return lines[0]


def _write(tmp_path, text):
    path = tmp_path / "config.yaml"
    path.write_text(open(TINY).read() + text)
    return str(path)


def test_unknown_yaml_key_is_named(tmp_path, capsys):
    line = _fails(capsys, "--config", _write(tmp_path, "learning_rat: 1.0e-5\n"))
    assert "learning_rat" in line


def test_unknown_command_line_argument(capsys):
    assert "--no_such_field" in _fails(capsys, "--config", TINY, "--no_such_field", "1")


def test_bad_value_is_one_line(capsys):
    assert "--max_steps" in _fails(capsys, "--config", TINY, "--max_steps", "many")


def test_unknown_reward_name(capsys, tmp_path):
    line = _fails(capsys, "--config", TINY, "--reward_funcs", "shell_binry", "--output_dir", str(tmp_path))
    assert line.startswith("error: reward_funcs:") and "shell_binry" in line


def test_reward_weights_must_match(capsys, tmp_path):
    line = _fails(capsys, "--config", TINY, "--reward_weights", "1.0", "0.5", "--output_dir", str(tmp_path))
    assert line.startswith("error: reward_weights:")


def test_generation_batch_not_divisible_into_groups(capsys, tmp_path):
    line = _fails(capsys, "--config", TINY, "--num_generations", "3", "--output_dir", str(tmp_path))
    assert "num_generations" in line


def test_bad_modality_and_missing_mix_fraction(capsys, tmp_path):
    assert _fails(capsys, "--config", TINY, "--modality", "audio").startswith("error: modality:")
    assert _fails(capsys, "--config", TINY, "--modality", "mixed").startswith("error: image_fraction:")


def test_trainable_side_is_checked_before_anything_is_written(capsys, tmp_path):
    out = tmp_path / "run"
    line = _fails(capsys, "--config", TINY, "--trainable", "text", "--output_dir", str(out))
    assert line.startswith("error: trainable:") and "'text'" in line
    line = _fails(capsys, "--config", TINY, "--trainable", "language", "--use_peft", "true", "--output_dir", str(out))
    assert line.startswith("error: trainable:") and "use_peft" in line
    assert not out.exists()


def test_missing_dataset_is_named(capsys, tmp_path, tiny_gemma3_dir):
    line = _fails(capsys, "--config", TINY, "--dataset_path", str(tmp_path / "absent"),
                  "--model_name_or_path", str(tiny_gemma3_dir),
                  "--generate_data_if_missing", "false", "--output_dir", str(tmp_path / "out"))
    assert line.startswith("error: dataset_path:")
    assert not (tmp_path / "out" / "run_info.json").exists()


def test_too_few_training_trajectories(capsys, tmp_path, shell_dataset_dir, tiny_gemma3_dir):
    line = _fails(capsys, "--config", TINY, "--dataset_path", str(shell_dataset_dir), "--num_train_trajectories", "1000",
                  "--model_name_or_path", str(tiny_gemma3_dir),
                  "--output_dir", str(tmp_path / "out"))
    assert line.startswith("error: num_train_trajectories:")


def test_vllm_asked_for_but_not_installed(capsys, tmp_path):
    import importlib.util

    if importlib.util.find_spec("vllm") is not None:  # an optional extra, absent from the test environment
        pytest.skip("vLLM is installed here")
    assert _fails(capsys, "--config", TINY, "--use_vllm", "true").startswith("error: use_vllm:")


@pytest.mark.parametrize(("name", "learning_rate", "batch"), [
    ("grpo_chess_text", 5e-7, 4), ("grpo_shell_text", 1e-7, 4),
    ("grpo_chess_image", 5e-7, 1), ("grpo_shell_image", 5e-7, 1)])
def test_paper_configs_hold_table_6_2(name, learning_rate, batch):
    from grpo.config import validate_script_args

    path = os.path.join(os.path.dirname(TINY), f"{name}.yaml")
    # use_cpu: bf16 is refused on a machine without a GPU; nothing else changes
    script_args, training_args, model_args = train.parse_args(["--config", path, "--use_cpu", "true"])
    validate_script_args(script_args, training_args, model_args)
    assert training_args.optim == "adafactor" and training_args.learning_rate == learning_rate
    assert training_args.per_device_train_batch_size == batch and training_args.gradient_accumulation_steps == 16
    assert training_args.num_generations == 8 and training_args.generation_batch_size == batch * 16
    assert (script_args.num_actions, script_args.num_train_trajectories) == (10, 10000)
    assert training_args.max_completion_length == (512 if "shell" in name else 1024) and training_args.beta == 0.04
    # fp32 master weights under bf16 autocast (the learning rate is below bfloat16's resolution), sdpa attention,
    # Table 6.2's effective batch guarded, and vLLM sized to the prompts instead of Gemma 3's 131,072 tokens
    assert model_args.dtype == "float32" and training_args.bf16 and model_args.attn_implementation == "sdpa"
    assert script_args.effective_batch_size == batch * 16
    assert training_args.max_completion_length < training_args.vllm_max_model_length <= 8192
    written = {line.split(":")[0] for line in open(path) if line[:1].isalpha()}
    for unset_by_paper in ("beta", "loss_type", "temperature", "max_completion_length", "epsilon",
                           "num_iterations", "top_p", "scale_rewards", "mask_truncated_completions", "seed"):
        assert unset_by_paper in written, unset_by_paper


def test_paper_effective_batch_is_kept_or_refused_naming_the_accumulation(capsys, tmp_path):
    paper = os.path.join(os.path.dirname(TINY), "grpo_shell_text.yaml")
    line = _fails(capsys, "--config", paper, "--use_cpu", "true", "--gradient_accumulation_steps", "8",
                  "--output_dir", str(tmp_path))
    assert line == ("error: gradient_accumulation_steps: 4 per device x 8 accumulated x 1 processes = 32 completions "
                    "per optimizer step, but the recipe is written for 64: pass --gradient_accumulation_steps 16")


@pytest.mark.parametrize(("processes", "fix", "accumulation"), [
    (2, "pass --gradient_accumulation_steps 8", 8), (8, "pass --gradient_accumulation_steps 2", 2),
    (3, "use a process count that divides 16", None)])
def test_several_processes_need_less_accumulation(processes, fix, accumulation):
    from types import SimpleNamespace

    from grpo.config import ConfigError, ScriptArguments, _check_effective_batch

    script_args = ScriptArguments(effective_batch_size=64)
    training_args = SimpleNamespace(per_device_train_batch_size=4, gradient_accumulation_steps=16,
                                    world_size=processes)
    with pytest.raises(ConfigError, match=fix):
        _check_effective_batch(script_args, training_args)
    if accumulation is not None:  # the suggested value passes
        training_args.gradient_accumulation_steps = accumulation
        _check_effective_batch(script_args, training_args)


def test_chess_only_prompt_style_on_shell(capsys, tmp_path):
    line = _fails(capsys, "--config", TINY, "--prompt_style", "fen-trace", "--output_dir", str(tmp_path))
    assert line.startswith("error: prompt_style:")


def test_generated_trajectories_must_be_long_enough(capsys, tmp_path):
    line = _fails(capsys, "--config", TINY, "--generate_num_actions", "2", "--output_dir", str(tmp_path))
    assert line.startswith("error: generate_num_actions:")


def test_a_dataset_without_action_images_is_named():
    import datasets

    from grpo.config import ConfigError, ScriptArguments
    from grpo.data import _check_images

    no_images = datasets.Dataset.from_list([{"example_id": "a", "image_actions": []}])
    with pytest.raises(ConfigError, match="^modality: modality 'image' needs action images, which d lacks"):
        _check_images(no_images, ScriptArguments(dataset_path="d"), "modality", "image")


PAPER_CONFIGS = ["grpo_chess_text", "grpo_shell_text", "grpo_chess_image", "grpo_shell_image"]


@pytest.mark.parametrize("name", PAPER_CONFIGS)
def test_settings_the_paper_leaves_open_are_written_and_explained(name):
    path = os.path.join(os.path.dirname(TINY), f"{name}.yaml")
    lines = {line.split(":")[0]: line for line in open(path) if line[:1].isalpha()}
    for unset_by_paper in ("beta", "loss_type", "temperature", "top_p", "top_k", "max_completion_length",
                           "epsilon", "max_grad_norm", "num_iterations", "scale_rewards", "entropy_coef",
                           "mask_truncated_completions", "lr_scheduler_type", "warmup_steps", "seed",
                           "use_vllm", "vllm_mode", "activation_checkpointing", "use_peft"):
        assert "#" in lines[unset_by_paper], f"{unset_by_paper} has no comment in {name}.yaml"
    assert "4 x 16 = 64 completions" in open(path).read() or "1 x 16 = 16 completions" in open(path).read()


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(os.path.dirname(TINY), "accelerate", "*.yaml"))))
def test_accelerate_configs_load_with_accelerate(path):
    from accelerate.commands.config.config_args import ClusterConfig, load_config_from_file

    config = load_config_from_file(path)  # refuses unknown keys
    assert isinstance(config, ClusterConfig) and config.num_machines == 1
    expected = {"single_gpu": ("NO", 1), "multi_gpu_ddp": ("MULTI_GPU", None), "deepspeed_zero2": ("DEEPSPEED", None),
                "deepspeed_zero3": ("DEEPSPEED", None), "fsdp": ("FSDP", None)}[os.path.basename(path)[:-5]]
    assert config.distributed_type.value == expected[0]
    assert expected[1] is None or config.num_processes == expected[1]
    if "zero" in path:
        assert config.deepspeed_config["zero_stage"] == int(path[-6])
    if "fsdp" in path:
        assert config.fsdp_config["fsdp_version"] == 2


def test_all_five_accelerate_setups_exist():
    folder = os.path.join(os.path.dirname(TINY), "accelerate")
    assert sorted(os.listdir(folder)) == [
        "deepspeed_zero2.yaml", "deepspeed_zero3.yaml", "fsdp.yaml", "multi_gpu_ddp.yaml", "single_gpu.yaml"]


def _sft_and_grpo(domain, modality):
    from sft_warmup.train import parse_args as parse_sft

    config_dir = os.path.dirname(TINY)
    sft, sft_training, sft_model = parse_sft(
        ["--config", os.path.join(config_dir, f"sft_{domain}_{modality}_tiny.yaml")])
    grpo, grpo_training, grpo_model = train.parse_args(
        ["--config", os.path.join(config_dir, f"grpo_{domain}_{modality}_tiny.yaml")])
    return sft, sft_training, sft_model, grpo, grpo_training, grpo_model


@pytest.mark.parametrize("domain", ["chess", "shell"])
@pytest.mark.parametrize("modality", ["text", "image"])
def test_tiny_sft_and_grpo_configs_share_data_and_model(domain, modality):
    sft, sft_training, sft_model, grpo, grpo_training, grpo_model = _sft_and_grpo(domain, modality)
    assert grpo.dataset_path == sft.dataset_path == f"data/{domain}_tiny"
    assert grpo.generate_data_if_missing and sft.generate_data_if_missing
    assert grpo.generate_counts == sft.generate_counts and grpo.generate_seed == sft.generate_seed
    assert (grpo.generate_num_actions or grpo.num_actions, grpo.image_size) == (
        sft.generate_num_actions or sft.num_actions, sft.image_size)
    assert sft_model.model_name_or_path is None  # the SFT tiny configs build the tiny model ...
    assert grpo.tiny_model_dir == sft.tiny_model_dir == "runs/tiny_models/gemma3_test"  # ... where GRPO looks
    assert (grpo.tiny_model_family, grpo.tiny_model_size) == (sft.tiny_model_family, sft.tiny_model_size)
    assert grpo_training.seed == sft_training.seed  # the seed either stage builds the shared tiny model with
    # GRPO starts from the SFT warm-up's output when it is there
    assert grpo_model.model_name_or_path == f"runs/sft_{domain}_{modality}_tiny"


def test_sft_and_grpo_generate_the_same_shared_dataset(tmp_path):
    """Whichever stage runs first, the shared folder holds the same data."""
    from training.inputs import ensure_dataset

    sft, _, _, grpo, _, _ = _sft_and_grpo("shell", "text")
    sft.dataset_path, grpo.dataset_path = str(tmp_path / "by_sft"), str(tmp_path / "by_grpo")
    ensure_dataset(sft)
    ensure_dataset(grpo)
    hashes = [json.loads((tmp_path / name / "data_gen.json").read_text())["content_hash"]
              for name in ("by_sft", "by_grpo")]
    assert hashes[0] == hashes[1]


def test_tiny_model_folder_of_another_size_is_named(capsys, tmp_path, tiny_gemma3_dir):
    line = _fails(capsys, "--config", TINY, "--model_name_or_path", str(tmp_path / "no-sft-output"),
                  "--tiny_model_dir", str(tiny_gemma3_dir), "--tiny_model_size", "demo",
                  "--output_dir", str(tmp_path / "out"))
    assert line.startswith("error: tiny_model_dir:") and "not gemma3 demo" in line
    assert not (tmp_path / "out").exists()
