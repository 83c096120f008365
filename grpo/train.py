"""GRPO training of a VLM on one MET-Bench domain and modality, with cross-modal evaluation.

    accelerate launch grpo/train.py --config configs/grpo_shell_text.yaml [--any_field value ...]
    python grpo/train.py --config configs/grpo_shell_text_tiny.yaml
"""

from __future__ import annotations

import logging
import os
import sys

if __package__ in (None, ""):  # run as a script: make the project importable without installing it
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from trl import GRPOConfig, ModelConfig  # noqa: E402

from grpo.config import ScriptArguments  # noqa: E402
from grpo.report import EVAL_LOG_NAME  # noqa: E402

logger = logging.getLogger("grpo.train")
SAMPLES_NAME = "samples.jsonl"
# The step logs of a run, and whether a line of step s is written before checkpoint-s is saved (training.output_dir)
STEP_LOGS = {EVAL_LOG_NAME: True, SAMPLES_NAME: False}


def parse_args(argv: list[str] | None = None) -> tuple[ScriptArguments, GRPOConfig, ModelConfig]:
    """(ScriptArguments, GRPOConfig, ModelConfig) from --config YAML and command-line overrides."""
    from training.args import parse_args as parse

    return parse((ScriptArguments, GRPOConfig, ModelConfig), argv)


def resolved_config(script_args, training_args, model_args) -> dict:
    from dataclasses import asdict

    return {"script": asdict(script_args), "training": training_args.to_dict(), "model": asdict(model_args)}


def load_policy(model_args, training_args):
    from accelerate import PartialState

    from models.loading import load_model_and_processor, prepare_for_training

    device_map = None
    if model_args.load_in_4bit or model_args.load_in_8bit:
        import torch

        if torch.cuda.is_available():
            device_map = {"": PartialState().local_process_index}
    model, processor = load_model_and_processor(
        model_args.model_name_or_path,
        dtype=model_args.dtype or "auto",
        attn_implementation=model_args.attn_implementation,
        trust_remote_code=training_args.trust_remote_code,
        load_in_4bit=model_args.load_in_4bit,
        device_map=device_map,
        revision=model_args.model_revision,
    )
    if getattr(model, "is_loaded_in_4bit", False) or getattr(model, "is_loaded_in_8bit", False):
        # bitsandbytes needs this before any forward pass (see models.loading); TRL then adds the adapter.
        model = prepare_for_training(model, gradient_checkpointing=training_args.gradient_checkpointing)
    return model, processor


def build_reward_funcs(script_args, training_args):
    from accelerate import PartialState

    from grpo.diagnostics import with_diagnostics
    from rewards import REWARDS

    funcs = [REWARDS[name] for name in script_args.reward_funcs]
    samples_path = os.path.join(training_args.output_dir, SAMPLES_NAME)
    # The first reward carries the diagnostics so that they are recorded once per generation.
    funcs[0] = with_diagnostics(funcs[0], script_args.domain, samples_path, script_args.num_samples_to_save,
                                PartialState().is_main_process)
    return funcs


def build_trainer(script_args, training_args, model_args, callbacks_enabled: bool = True):
    """Everything up to `trainer.train()`: returns (trainer, train_dataset)."""
    from grpo.callbacks import CrossModalEvalCallback
    from grpo.data import batch_groups, build_eval_source, build_train_dataset
    from grpo.reference import reference_kwargs_warning_silenced, reference_model_kwargs
    from grpo.trainer import CrossModalGRPOTrainer
    from training.optim import optimizer_cls_and_kwargs
    from training.precision import check_updates_survive
    from training.weight_change import WeightChangeCallback

    train_dataset, source = build_train_dataset(script_args)
    model, processor = load_policy(model_args, training_args)
    if script_args.trainable != "all":  # the optimizer then steps only what stays trainable
        from models.trainable import set_trainable

        set_trainable(model, script_args.trainable)
    peft_config = None
    if model_args.use_peft:
        from models.lora import lora_config_from_args

        peft_config = lora_config_from_args(model_args)
    else:  # LoRA adapters are created in float32; full fine-tuning steps the loaded weights themselves
        check_updates_survive(model, training_args.learning_rate)  # VanishingUpdatesError: one line, on dtype
    training_args.model_init_kwargs = reference_model_kwargs(model, model_args, training_args)
    with reference_kwargs_warning_silenced():
        trainer = CrossModalGRPOTrainer(
            model=model,
            reward_funcs=build_reward_funcs(script_args, training_args),
            args=training_args,
            train_dataset=train_dataset,
            processing_class=processor,
            peft_config=peft_config,
            alignment_coef=script_args.alignment_coef,
            alignment_estimator=script_args.alignment_estimator,
            batch_groups=batch_groups(script_args, source),
        )
    trainer.optimizer_cls_and_kwargs = optimizer_cls_and_kwargs(training_args)  # Adafactor that steps FSDP2 shards
    trainer.add_callback(WeightChangeCallback().bind(trainer))
    if callbacks_enabled and script_args.cross_modal_eval:
        settings = [(m, script_args.eval_image_fraction if m == "mixed" else None)
                    for m in script_args.eval_modalities]
        callback = CrossModalEvalCallback(
            build_eval_source(script_args), processor, domain=script_args.domain, settings=settings,
            every_steps=script_args.eval_every_steps, max_new_tokens=script_args.eval_max_new_tokens,
            batch_size=script_args.eval_batch_size, output_dir=training_args.output_dir,
            eval_on_start=script_args.cross_modal_eval_on_start, trained_modality=script_args.modality,
            representation_count=(script_args.representation_num_examples or script_args.eval_num_examples)
            if script_args.cross_modal_representations else None,
        )
        trainer.add_callback(callback.bind(trainer))
    return trainer, train_dataset


def write_provenance(output_dir: str, config: dict, dataset) -> None:
    from common.run_info import write_run_info

    write_run_info(output_dir, config, dataset=dataset)


def save_final(trainer, output_dir: str) -> None:
    """Full model in output_dir (LoRA merged), the adapter alone in output_dir/adapter/."""
    from models.lora import save_final_model

    trainer.accelerator.wait_for_everyone()
    save_final_model(trainer, trainer.processing_class, output_dir)  # every rank: sharded weights are gathered
    trainer.accelerator.wait_for_everyone()


def prepare(script_args, training_args, model_args):
    """Checks, the model, the data and the output folder: (trainer, train_dataset, checkpoint to resume from).
    Every input problem raises a one-line error here, before the output folder is touched."""
    from grpo.config import validate_script_args
    from training.inputs import prepare_inputs
    from training.output_dir import plan_output_dir

    from training.distributed import enable_fsdp_on_cpu

    enable_fsdp_on_cpu(training_args)  # before the trainer builds its Accelerator
    validate_script_args(script_args, training_args, model_args)
    plan = plan_output_dir(training_args.output_dir, training_args.resume_from_checkpoint,
                           script_args.overwrite_output_dir)
    prepare_inputs(script_args, training_args, model_args)
    trainer, train_dataset = build_trainer(script_args, training_args, model_args)
    return trainer, train_dataset, plan.apply(STEP_LOGS)


def train(script_args, training_args, model_args, prepared=None) -> str:
    """Run GRPO and save the final model; returns output_dir."""
    from training.checkpoints import load_resumed_weights

    trainer, train_dataset, resume = prepared or prepare(script_args, training_args, model_args)
    if trainer.accelerator.is_main_process:
        write_provenance(training_args.output_dir,
                         resolved_config(script_args, training_args, model_args), train_dataset)
    trainer.accelerator.wait_for_everyone()
    load_resumed_weights(trainer, resume)
    trainer.train(resume_from_checkpoint=resume)
    save_final(trainer, training_args.output_dir)
    if trainer.accelerator.is_main_process:  # the reward curve and run time, also when no checkpoint was written
        trainer.state.save_to_json(os.path.join(training_args.output_dir, "trainer_state.json"))
    return training_args.output_dir


def main(argv: list[str] | None = None) -> int:
    from training.entry import run_entry_point

    return run_entry_point(parse_args, prepare, train, argv)


if __name__ == "__main__":
    sys.exit(main())
