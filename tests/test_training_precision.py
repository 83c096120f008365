"""Updates that vanish in bfloat16: the start-up check, and a step at the paper's rate under the paper's dtype
settings (float32 master weights, bfloat16 autocast) that moves the weights."""

import os

import pytest
import torch
from transformers.optimization import Adafactor as StockAdafactor

from grpo import train
from training.precision import VanishingUpdatesError, check_updates_survive, moving_share

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")


@pytest.mark.parametrize("learning_rate", [1e-7, 5e-7, 1e-5])
def test_the_check_predicts_what_one_bfloat16_adafactor_step_does(learning_rate):
    """One Adafactor step (as the Trainer builds it) on 2048 x 512 weights of spread 0.02, unit-RMS gradient."""
    torch.manual_seed(0)
    weights = (torch.randn(2048, 512) * 0.02).bfloat16()
    moved = {}
    for dtype in (torch.bfloat16, torch.float32):
        parameter = torch.nn.Parameter(weights.to(dtype).clone())
        parameter.grad = torch.randn_like(parameter)
        StockAdafactor([parameter], lr=learning_rate, scale_parameter=False, relative_step=False).step()
        moved[dtype] = (parameter.detach() != weights.to(dtype)).float().mean().item()
    predicted = moving_share(weights, learning_rate)
    assert moved[torch.float32] > 0.99 and moving_share(weights.float(), learning_rate) == 1.0
    assert moved[torch.bfloat16] < 0.2 and moved[torch.bfloat16] / 2 < predicted < moved[torch.bfloat16] * 2


def test_bfloat16_weights_at_the_papers_rate_are_refused_naming_the_fix():
    model = torch.nn.Linear(512, 512).bfloat16()
    torch.nn.init.normal_(model.weight, std=0.02)
    with pytest.raises(VanishingUpdatesError, match=r"^dtype: .* below bfloat16's resolution for 99\.\d% .*dtype: float32"):
        check_updates_survive(model, 1e-7)
    assert check_updates_survive(model.float(), 1e-7) is None  # float32: nothing to check
    model.weight.requires_grad_(False)
    model.bias.requires_grad_(False)
    assert check_updates_survive(model, 1e-7) is None  # nothing trainable in bfloat16 (as under LoRA)


def _paper_args(name, tmp_path, model_dir, data_dir, *extra):
    """A paper config as written, on the tiny model and dataset: one optimizer step of one group of 8, on CPU
    (bf16 stays on: bfloat16 autocast works on CPU too)."""
    return ["--config", os.path.join(CONFIGS, f"{name}.yaml"), "--use_cpu", "true",
            "--model_name_or_path", str(model_dir), "--dataset_path", str(data_dir),
            "--num_train_trajectories", "16", "--max_steps", "1", "--max_completion_length", "8",
            "--per_device_train_batch_size", "8", "--gradient_accumulation_steps", "1",
            "--effective_batch_size", "8", "--cross_modal_eval", "false", "--report_to", "none",
            "--save_strategy", "no", "--output_dir", str(tmp_path / "run"),
            # a random model earns reward 0 everywhere: the entropy term gives the step a gradient
            "--entropy_coef", "0.01", *extra]


def test_paper_config_with_bfloat16_weights_stops_at_start_up(tmp_path, capsys, tiny_gemma3_dir, shell_dataset_dir):
    assert train.main(_paper_args("grpo_shell_text", tmp_path, tiny_gemma3_dir, shell_dataset_dir,
                                  "--dtype", "bfloat16")) == 2
    lines = [line for line in capsys.readouterr().err.strip().splitlines() if "Loading weights" not in line]
    assert len(lines) == 1 and lines[0].startswith("error: dtype: learning_rate 1e-07 is below bfloat16's")
    assert "dtype: float32" in lines[0] and not (tmp_path / "run" / "run_info.json").exists()


@pytest.mark.slow
def test_a_grpo_step_at_the_papers_rate_moves_the_float32_master_weights(tmp_path, tiny_gemma3_dir,
                                                                         shell_dataset_dir):
    from grpo.config import validate_script_args
    from models.loading import attention_implementations
    from training.optim import Adafactor

    script_args, training_args, model_args = train.parse_args(
        _paper_args("grpo_shell_text", tmp_path, tiny_gemma3_dir, shell_dataset_dir))
    validate_script_args(script_args, training_args, model_args)
    assert training_args.learning_rate == 1e-7 and training_args.bf16
    trainer, _ = train.build_trainer(script_args, training_args, model_args)
    language = {name: p.detach().clone() for name, p in trainer.model.named_parameters()
                if p.requires_grad and "language_model" in name}
    assert {p.dtype for p in trainer.model.parameters()} == {torch.float32}
    # the reference of the KL term: bfloat16 (never trained), the policy's attention tower by tower
    assert trainer.ref_model.dtype == torch.bfloat16
    assert attention_implementations(trainer.ref_model) == attention_implementations(trainer.model)
    compute = []
    layer = trainer.model.model.language_model.layers[0].self_attn.q_proj
    hook = layer.register_forward_hook(lambda module, inputs, output: compute.append(output.dtype))
    trainer.train()
    hook.remove()

    assert isinstance(trainer.optimizer.optimizer, Adafactor)
    assert set(compute) == {torch.bfloat16}  # the matmuls ran in bfloat16, the weights stayed float32
    changed = [(p.detach() != language[name]).float().mean().item() for name, p in trainer.model.named_parameters()
               if name in language]
    assert sum(changed) / len(changed) > 0.95
    logged = [entry for entry in trainer.state.log_history if "weights/changed_fraction" in entry]
    assert len(logged) == 1 and logged[0]["weights/changed_fraction"] > 0.95
    assert 0 < logged[0]["weights/update_ratio"] < 1e-4


def _sft_paper_args(tmp_path, model_dir, data_dir, *extra):
    return ["--config", os.path.join(CONFIGS, "sft_gemma3_4b_shell_text.yaml"), "--use_cpu", "true",
            "--model_name_or_path", str(model_dir), "--dataset_path", str(data_dir),
            "--generate_data_if_missing", "false", "--num_demonstrations", "8", "--max_steps", "2",
            "--per_device_train_batch_size", "4", "--gradient_accumulation_steps", "1", "--logging_steps", "1",
            # at the paper's rate from the first step (the schedule's warm-up starts at 0)
            "--lr_scheduler_type", "constant", "--warmup_steps", "0", "--output_dir", str(tmp_path / "sft"), *extra]


@pytest.mark.slow
def test_an_sft_step_of_the_paper_config_moves_its_float32_adapters(tmp_path, tiny_gemma3_dir, shell_dataset_dir):
    """The paper's SFT config keeps the base in bfloat16 and trains LoRA: the adapters are float32, and move."""
    from sft_warmup import train as sft

    script_args, training_args, model_args = sft.parse_args(_sft_paper_args(tmp_path, tiny_gemma3_dir,
                                                                            shell_dataset_dir))
    trainer, _, _ = sft.prepare(script_args, training_args, model_args)
    trainable = {name: p for name, p in trainer.model.named_parameters() if p.requires_grad}
    assert trainable and {p.dtype for p in trainable.values()} == {torch.float32}
    frozen = {p.dtype for name, p in trainer.model.named_parameters()
              if not p.requires_grad and "language_model" in name and name.endswith("proj.base_layer.weight")}
    assert frozen == {torch.bfloat16}
    trainer.train()
    logged = [entry["weights/changed_fraction"] for entry in trainer.state.log_history
              if "weights/changed_fraction" in entry]
    # step 1 moves lora_B only (lora_A's gradient is zero while B is), step 2 both
    assert len(logged) == 2 and logged[0] == pytest.approx(0.5, abs=0.01) and logged[1] > 0.95


def test_sft_full_fine_tuning_in_bfloat16_at_a_tiny_rate_is_one_error_line(tmp_path, capsys, tiny_gemma3_dir,
                                                                          shell_dataset_dir):
    from sft_warmup import train as sft

    code = sft.main(_sft_paper_args(tmp_path, tiny_gemma3_dir, shell_dataset_dir, "--use_peft", "false",
                                    "--learning_rate", "1e-7"))
    lines = [line for line in capsys.readouterr().err.strip().splitlines() if "Loading weights" not in line]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: dtype: learning_rate 1e-07 is below")
    assert not (tmp_path / "sft" / "run_info.json").exists()
