"""grpo.trainer: the cross-modal alignment term (zero and absent at coefficient 0, a non-zero term with gradients
otherwise) and modality-grouped batches for per-trajectory mixing."""

import collections

import pytest
import torch

from grpo.config import ConfigError, ScriptArguments, validate_script_args
from grpo.trainer import ALIGNMENT_PROMPT, CrossModalGRPOTrainer, GroupedRepeatSampler


# -- the sampler ----------------------------------------------------------------------------------------------------
def _draw(groups, batch_size=3, mini=2, repeat=2, seed=0):
    sampler = GroupedRepeatSampler(list(range(len(groups))), groups=groups, mini_repeat_count=mini,
                                   batch_size=batch_size, repeat_count=repeat, shuffle=True, seed=seed)
    return sampler, list(sampler)


def test_grouped_sampler_never_mixes_groups_within_a_batch():
    groups = ["image" if i % 3 == 0 else "text" for i in range(31)]  # 11 image rows, 20 text rows
    sampler, indices = _draw(groups)
    assert len(indices) == len(sampler) == (11 // 3 + 20 // 3) * 3 * 2 * 2
    block = 3 * 2 * 2  # one batch of 3 distinct prompts, each twice, the batch repeated twice
    seen = collections.Counter()
    for start in range(0, len(indices), block):
        chunk = indices[start:start + block]
        assert len({groups[i] for i in chunk}) == 1
        distinct = list(dict.fromkeys(chunk))
        assert len(distinct) == 3 and chunk == [i for _ in range(2) for i in distinct for _ in range(2)]
        seen.update(distinct)
    assert set(seen.values()) == {1}  # no prompt drawn twice per epoch
    batch_groups = [groups[indices[s]] for s in range(0, len(indices), block)]
    assert "image" in batch_groups and "text" in batch_groups
    assert batch_groups != sorted(batch_groups) or batch_groups != sorted(batch_groups, reverse=True)  # interleaved


def test_grouped_sampler_is_seeded_and_checks_its_labels():
    groups = ["a", "b"] * 12
    assert _draw(groups, seed=1)[1] == _draw(groups, seed=1)[1]
    assert _draw(groups, seed=1)[1] != _draw(groups, seed=2)[1]
    with pytest.raises(ValueError, match="group labels"):
        GroupedRepeatSampler(list(range(5)), groups=["a"] * 4, mini_repeat_count=1, batch_size=1)


# -- config ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("changes, field", [
    ({"mix_per": "episode", "modality": "mixed", "image_fraction": 0.5}, "mix_per"),
    ({"mix_per": "trajectory"}, "mix_per"),
    ({"alignment_coef": -1.0}, "alignment_coef"),
    ({"alignment_coef": 0.1, "modality": "image"}, "alignment_coef"),
    ({"alignment_estimator": "exact"}, "alignment_estimator"),
])
def test_bad_cross_modal_settings_name_their_field(changes, field):
    from trl import GRPOConfig, ModelConfig

    args = ScriptArguments(**changes)
    training = GRPOConfig(output_dir="unused", per_device_train_batch_size=8, num_generations=8, use_cpu=True,
                          bf16=False, report_to=[])
    with pytest.raises(ConfigError) as error:
        validate_script_args(args, training, ModelConfig(model_name_or_path="m"))
    assert error.value.field_name == field


# -- the trainer ----------------------------------------------------------------------------------------------------
def _trainer(model_dir, dataset_dir, tmp_path, cls, paired_columns=None, **extra):
    from trl import GRPOConfig

    from grpo.data import build_train_dataset
    from models.loading import load_model_and_processor
    from rewards import REWARDS

    script = ScriptArguments(domain="shell", num_actions=3, num_train_trajectories=4, dataset_path=str(dataset_dir),
                             image_size=112, alignment_coef=float(
                                 extra.get("alignment_coef", 0.0) if paired_columns is None else paired_columns))
    dataset, _ = build_train_dataset(script)
    torch.manual_seed(0)
    model, processor = load_model_and_processor(str(model_dir), dtype="float32", attn_implementation="eager")
    args = GRPOConfig(output_dir=str(tmp_path / cls.__name__), per_device_train_batch_size=4, num_generations=4,
                      max_completion_length=6, use_cpu=True, bf16=False, report_to=[], beta=0.0, loss_type="grpo",
                      seed=0, temperature=1.0, top_k=0, top_p=1.0)
    trainer = cls(model=model, reward_funcs=[REWARDS["shell_binary"]], args=args, train_dataset=dataset,
                  processing_class=processor, **extra)
    trainer.current_gradient_accumulation_steps = 1  # set by train(); the loss is called directly here
    return trainer


def _generation_batch(trainer):
    torch.manual_seed(1)
    trainer.model.train()
    rows = [trainer.train_dataset[0]] * 2 + [trainer.train_dataset[1]] * 2  # two prompts, two completions each
    return trainer._generate_and_score_completions(rows)


@pytest.fixture(scope="module")
def tiny_paths(tiny_gemma3_dir, shell_dataset_dir):
    return tiny_gemma3_dir, shell_dataset_dir


def test_zero_coefficient_is_plain_grpo(tiny_paths, tmp_path):
    from trl import GRPOTrainer

    ours = _trainer(*tiny_paths, tmp_path, CrossModalGRPOTrainer, alignment_coef=0.0)
    plain = _trainer(*tiny_paths, tmp_path, GRPOTrainer)
    assert "alignment_prompt" not in ours.train_dataset[0]
    inputs = _generation_batch(ours)
    assert ALIGNMENT_PROMPT not in inputs
    with torch.no_grad():
        assert torch.equal(ours._compute_loss(ours.model, inputs), plain._compute_loss(plain.model, inputs))
    assert "alignment/kl" not in ours._metrics["train"]


@pytest.mark.parametrize("estimator", ["full", "sampled"])
def test_positive_coefficient_adds_a_non_zero_term_with_gradients(tiny_paths, tmp_path, estimator):
    from trl import GRPOTrainer

    ours = _trainer(*tiny_paths, tmp_path, CrossModalGRPOTrainer, alignment_coef=0.5, alignment_estimator=estimator)
    inputs = _generation_batch(ours)
    paired = inputs[ALIGNMENT_PROMPT]
    assert len(paired) == 4 and all(len(p["images"]) == 3 for p in paired)  # each row's own image prompt

    term = ours.alignment_term(ours.model, inputs)
    assert term.item() > 1e-6
    ours.model.zero_grad()
    term.backward()
    # The image side is what the term trains. (The tiny Gemma 3's projector starts at zero, as transformers
    # initialises it, so the vision tower behind it gets no gradient until the projector has moved.)
    image_side = [p.grad for n, p in ours.model.named_parameters()
                  if "multi_modal_projector" in n and p.grad is not None]
    assert image_side and any(g.abs().sum() > 0 for g in image_side)

    ours.model.zero_grad()
    loss = ours._compute_loss(ours.model, inputs)
    with torch.no_grad():
        base = GRPOTrainer._compute_loss(ours, ours.model, inputs)
        again = ours.alignment_term(ours.model, inputs)
    assert loss.item() == pytest.approx(base.item() + 0.5 * again.item(), rel=1e-5, abs=1e-7)
    assert ours._metrics["train"]["alignment/kl"]


def test_alignment_term_is_zero_when_the_image_prompt_is_the_text_prompt(tiny_paths, tmp_path):
    ours = _trainer(*tiny_paths, tmp_path, CrossModalGRPOTrainer, alignment_coef=1.0)
    inputs = _generation_batch(ours)
    processor = ours.processing_class
    # Pair each row with its own text prompt: the two policies are then one and the KL vanishes.
    text_rows = [ours.train_dataset[0]] * 2 + [ours.train_dataset[1]] * 2
    inputs[ALIGNMENT_PROMPT] = [{"prompt": row["prompt"], "images": []} for row in text_rows]
    original = ours._paired_image_inputs

    def text_inputs(prompts, device):
        texts = [processor.apply_chat_template(p["prompt"], add_generation_prompt=True, tokenize=False)
                 for p in prompts]
        processor.tokenizer.padding_side = "left"
        return dict(processor(text=texts, padding=True, return_tensors="pt"))

    ours._paired_image_inputs = text_inputs
    try:
        assert ours.alignment_term(ours.model, inputs).item() == pytest.approx(0.0, abs=1e-5)
    finally:
        ours._paired_image_inputs = original


def test_alignment_needs_the_paired_columns(tiny_paths, tmp_path):
    with pytest.raises(ValueError, match="alignment_prompt"):
        _trainer(*tiny_paths, tmp_path, CrossModalGRPOTrainer, paired_columns=False, alignment_coef=1.0)


def test_per_trajectory_mixing_builds_whole_text_or_whole_image_prompts(shell_dataset_dir):
    from grpo.data import batch_groups, build_train_dataset

    args = ScriptArguments(domain="shell", modality="mixed", image_fraction=0.5, mix_per="trajectory",
                           num_actions=3, num_train_trajectories=20, dataset_path=str(shell_dataset_dir),
                           image_size=112)
    dataset, source = build_train_dataset(args)
    groups = batch_groups(args, source)
    assert len(groups) == 20 and {"text", "image"} == set(groups)
    for i in range(20):
        row = dataset[i]
        placeholders = sum(part["type"] == "image" for part in row["prompt"][0]["content"])
        assert placeholders == len(row["images"]) == (3 if groups[i] == "image" else 0)
    per_action = ScriptArguments(domain="shell", modality="mixed", image_fraction=0.5, num_actions=3,
                                 num_train_trajectories=4, dataset_path=str(shell_dataset_dir))
    assert batch_groups(per_action, build_train_dataset(per_action)[1]) is None


# -- through grpo/train.py's parser and builder ---------------------------------------------------------------------
@pytest.mark.parametrize("options, metric", [
    (["--alignment_coef", "0.5", "--alignment_estimator", "sampled"], "alignment/kl"),
    (["--modality", "mixed", "--image_fraction", "0.5", "--mix_per", "trajectory"], None),
])
def test_config_options_train_a_step(tiny_gemma3_dir, shell_dataset_dir, tmp_path, options, metric):
    from pathlib import Path

    from grpo import train

    config = Path(__file__).resolve().parents[1] / "configs" / "grpo_shell_text_tiny.yaml"
    script, training, model = train.parse_args([
        "--config", str(config), "--model_name_or_path", str(tiny_gemma3_dir), "--tiny_model_family", "gemma3",
        "--dataset_path", str(shell_dataset_dir), "--output_dir", str(tmp_path / "run"), "--max_steps", "1",
        "--max_completion_length", "4", "--cross_modal_eval", "false", "--save_strategy", "no",
        "--num_train_trajectories", "8", *options])
    validate_script_args(script, training, model)
    trainer, _ = train.build_trainer(script, training, model)
    assert isinstance(trainer, CrossModalGRPOTrainer)
    trainer.train()
    logged = {key for entry in trainer.state.log_history for key in entry}
    assert "loss" in logged
    if metric:
        assert metric in logged
    else:
        assert trainer.batch_groups is not None and set(trainer.batch_groups) == {"text", "image"}
