"""SFT warm-up: TRL's SFTTrainer on checked step-by-step demonstrations.

    python sft_warmup/train.py --config configs/sft_shell_text_tiny.yaml [--key value ...]
    accelerate launch sft_warmup/train.py --config configs/sft_gemma3_4b_shell_image.yaml
    (python -m sft_warmup.train and accelerate launch -m sft_warmup.train work the same)

The final model is written to `output_dir` itself as a full model (with LoRA: merged; the adapter alone goes to
`output_dir/adapter/`), ready to be the GRPO stage's `model_name_or_path`.
"""

from __future__ import annotations

import os
import sys

if __package__ in (None, ""):  # run as a script: make the project importable without installing it
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from trl import ModelConfig, SFTConfig  # noqa: E402

from common.cli import UsageError, one_line  # noqa: E402
from sft_warmup.config import ScriptArguments  # noqa: E402
from sft_warmup.early_stop import LOG_FILE as CHECKS_NAME  # noqa: E402

# The step logs of a run, and whether a line of step s is written before checkpoint-s is saved (training.output_dir)
STEP_LOGS = {CHECKS_NAME: True}


def parse_args(argv: list[str] | None = None) -> tuple[ScriptArguments, SFTConfig, ModelConfig]:
    """(ScriptArguments, SFTConfig, ModelConfig) from --config YAML and command-line overrides."""
    from training.args import parse_args as parse

    return parse((ScriptArguments, SFTConfig, ModelConfig), argv)


def resolved_config(script_args, training_args, model_args) -> dict:
    from dataclasses import asdict

    return {"script": asdict(script_args), "training": training_args.to_dict(), "model": asdict(model_args)}


def load_model(model_args, training_args):
    from models.loading import load_model_and_processor, prepare_for_training

    revision = None if model_args.model_revision == "main" else model_args.model_revision
    model, processor = load_model_and_processor(
        model_args.model_name_or_path, dtype=model_args.dtype or "auto",
        attn_implementation=model_args.attn_implementation, trust_remote_code=training_args.trust_remote_code,
        load_in_4bit=model_args.load_in_4bit, revision=revision,
    )
    if model_args.load_in_4bit:
        model = prepare_for_training(model, gradient_checkpointing=training_args.gradient_checkpointing)
    elif not model_args.use_peft:  # LoRA adapters are created in float32; full fine-tuning steps these weights
        from training.precision import check_updates_survive

        check_updates_survive(model, training_args.learning_rate)  # VanishingUpdatesError: one line, on dtype
    return model, processor


def build_dataset(script_args, dataset_path: str | None, answers: dict[str, str] | None = None, seed: int = 0):
    """The SFT dataset; `answers` (example id -> completion) replaces the demonstrations (targets: self_text)."""
    from sft_warmup.dataset import build_perception_dataset, build_sft_dataset

    try:
        if script_args.task == "perception":
            return build_perception_dataset(script_args.domain, dataset_path=dataset_path,
                                            num_actions=script_args.num_actions,
                                            num_demonstrations=script_args.num_demonstrations,
                                            image_size=script_args.image_size,
                                            uniform_fraction=script_args.perception_uniform_fraction, seed=seed)
        return build_sft_dataset(
            script_args.domain, dataset_path=dataset_path, num_actions=script_args.num_actions,
            num_demonstrations=script_args.num_demonstrations, demo_style=script_args.demo_style,
            modality=script_args.modality, image_fraction=script_args.image_fraction,
            image_size=script_args.image_size, min_num_actions=script_args.min_num_actions,
            mix_per=script_args.mix_per, answers=answers,
        )
    except UsageError:
        raise
    except ValueError as error:  # too few rows, a row that cannot be demonstrated, a loader's complaint
        raise UsageError(f"cannot build demonstrations from {dataset_path or 'the official data'}: "
                         f"{one_line(error)}") from None


def own_answers(script_args, training_args, model_args, model, processor, dataset_path: str | None) -> list[dict]:
    """The self_text records: the model's greedy answers to the text prompts of the training rows, scored (an
    earlier record of the same rows and model in output_dir is read back instead of decoding again)."""
    import torch

    from data_gen.loader import load_split
    from sft_warmup.dataset import TRAIN_SPLIT, training_rows
    from sft_warmup.self_distill import own_text_answers, read_records

    if getattr(model, "is_loaded_in_4bit", False) and not torch.cuda.is_available():
        raise UsageError("targets self_text decodes before training, which a 4-bit model on CPU must not do "
                         "(see models.loading): use a GPU or an unquantized model")
    rows = training_rows(load_split(script_args.domain, path=dataset_path, split=TRAIN_SPLIT, images=False),
                         num_actions=script_args.num_actions, num_demonstrations=script_args.num_demonstrations,
                         min_num_actions=script_args.min_num_actions)
    # Every process decodes (greedy, so all get the same answers); the record is written once training starts.
    return own_text_answers(model, processor, rows, script_args.domain, model_name=model_args.model_name_or_path,
                            max_new_tokens=script_args.self_text_max_new_tokens,
                            batch_size=script_args.self_text_batch_size,
                            previous=read_records(training_args.output_dir),
                            progress=not training_args.disable_tqdm)


def in_modality_batches(dataset, training_args, script_args):
    """The dataset in sft_warmup.modality_batches' order for every batch of the run, read in that order."""
    from sft_warmup.modality_batches import by_modality

    batches = training_args.max_steps * training_args.gradient_accumulation_steps * training_args.world_size
    try:
        ordered = by_modality(dataset, training_args.per_device_train_batch_size, batches, training_args.seed,
                              script_args.text_first_batches * training_args.gradient_accumulation_steps
                              * training_args.world_size)
    except ValueError as error:
        raise UsageError(one_line(error)) from None
    training_args.train_sampling_strategy = "sequential"
    return ordered


def build_trainer(script_args, training_args, model_args, dataset_path: str | None):
    """Everything up to `trainer.train()`: returns (trainer, train_dataset, self_text records or None)."""
    from trl import SFTTrainer

    from models.lora import lora_config_from_args
    from sft_warmup.lengths import LENGTH_SAMPLERS, with_lengths
    from sft_warmup.self_distill import kept_answers
    from training.optim import optimizer_cls_and_kwargs
    from training.weight_change import WeightChangeCallback

    records = None
    grouped = training_args.train_sampling_strategy in LENGTH_SAMPLERS
    if script_args.modality_batches and training_args.train_sampling_strategy != "random":
        raise UsageError(f"modality_batches lays out its own batch order: leave train_sampling_strategy "
                         f"unset, got {training_args.train_sampling_strategy}")
    if script_args.modality_batches and training_args.max_steps < 1:
        raise UsageError("modality_batches lays out a fixed number of steps: set max_steps")
    if grouped and training_args.remove_unused_columns:
        raise UsageError(f"train_sampling_strategy {training_args.train_sampling_strategy} reads each example's "
                         "length from a column that TRL drops: set remove_unused_columns: false")
    if script_args.targets == "self_text":  # the targets come from the model itself: load it first
        model, processor = load_model(model_args, training_args)
        records = own_answers(script_args, training_args, model_args, model, processor, dataset_path)
        dataset = build_dataset(script_args, dataset_path, answers=kept_answers(records), seed=training_args.seed)
    else:
        dataset = build_dataset(script_args, dataset_path, seed=training_args.seed)
        model, processor = load_model(model_args, training_args)
    if grouped:
        dataset = with_lengths(dataset, processor, training_args.length_column_name)
    if script_args.modality_batches:
        dataset = in_modality_batches(dataset, training_args, script_args)
    if script_args.trainable != "all":
        from models.trainable import set_trainable

        if model_args.use_peft:
            raise UsageError(f"trainable: {script_args.trainable} trains full weights; it does not combine with use_peft")
        set_trainable(model, script_args.trainable)
    trainer = SFTTrainer(model=model, args=training_args, train_dataset=dataset, processing_class=processor,
                         peft_config=lora_config_from_args(model_args),
                         optimizer_cls_and_kwargs=optimizer_cls_and_kwargs(training_args))
    trainer.add_callback(WeightChangeCallback().bind(trainer))
    if script_args.stop_at_accuracy is not None:
        from sft_warmup.early_stop import AccuracyStop

        stop = AccuracyStop.from_script_args(script_args, processor, dataset_path, training_args.output_dir)
        trainer.add_callback(stop.bind(trainer))
    return trainer, dataset, records


def restore_token_count(trainer, checkpoint: str | None) -> None:
    """TRL's SFTTrainer keeps the token count it logs as `num_tokens` outside the trainer state, so a resumed run
    would count from 0 again: it goes on from the last count the checkpoint logged."""
    import json

    if checkpoint is None or not hasattr(trainer, "_total_train_tokens"):
        return
    with open(os.path.join(checkpoint, "trainer_state.json")) as handle:
        counts = [entry["num_tokens"] for entry in json.load(handle)["log_history"] if "num_tokens" in entry]
    if counts:
        trainer._total_train_tokens = counts[-1]


def prepare(script_args, training_args, model_args):
    """Checks, the model, the data and the output folder: (trainer, train_dataset, checkpoint to resume from).
    Every input problem raises a one-line error here, before the output folder is touched."""
    from training.distributed import enable_fsdp_on_cpu
    from training.inputs import prepare_inputs
    from training.output_dir import plan_output_dir

    enable_fsdp_on_cpu(training_args)  # before the trainer builds its Accelerator
    script_args.validate()
    script_args.validate_shared(model_args)
    plan = plan_output_dir(training_args.output_dir, training_args.resume_from_checkpoint,
                           script_args.overwrite_output_dir)
    dataset_path = prepare_inputs(script_args, training_args, model_args)
    trainer, dataset, records = build_trainer(script_args, training_args, model_args, dataset_path)
    resume = plan.apply(STEP_LOGS)
    if records is not None and trainer.is_world_process_zero():
        from sft_warmup.self_distill import write_records

        write_records(training_args.output_dir, records)
    return trainer, dataset, resume


def train(script_args, training_args, model_args, prepared=None) -> str:
    """Run SFT and save the final model; returns output_dir."""
    from common.run_info import write_run_info
    from models.lora import save_final_model
    from training.checkpoints import load_resumed_weights

    trainer, dataset, resume = prepared or prepare(script_args, training_args, model_args)
    if trainer.is_world_process_zero():  # what produced the warmed-up model
        write_run_info(training_args.output_dir, resolved_config(script_args, training_args, model_args),
                       dataset=dataset)
    load_resumed_weights(trainer, resume)
    restore_token_count(trainer, resume)
    trainer.train(resume_from_checkpoint=resume)
    save_final_model(trainer, trainer.processing_class, training_args.output_dir)
    if trainer.is_world_process_zero():  # the loss curve, also when no checkpoint was written or training stopped early
        trainer.state.save_to_json(os.path.join(training_args.output_dir, "trainer_state.json"))
    trainer.accelerator.wait_for_everyone()
    return training_args.output_dir


def main(argv: list[str] | None = None) -> int:
    from training.entry import run_entry_point

    return run_entry_point(parse_args, prepare, train, argv)


if __name__ == "__main__":
    sys.exit(main())
