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

from grpo.config import ConfigError  # noqa: E402

logger = logging.getLogger("grpo.train")


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def parse_args(argv: list[str] | None = None):
    """(ScriptArguments, GRPOConfig, ModelConfig) from --config YAML and command-line overrides."""
    from trl import GRPOConfig, ModelConfig, TrlParser

    from grpo.config import ScriptArguments

    parser = TrlParser((ScriptArguments, GRPOConfig, ModelConfig))
    parser.error = fail  # argparse's own errors (bad values) as one line, not the usage of ~300 fields
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--config" in argv:
        config_path = argv[argv.index("--config") + 1] if argv.index("--config") + 1 < len(argv) else None
        if config_path is None or not os.path.isfile(config_path):
            fail(f"config: no such file {config_path}")
    try:
        script_args, training_args, model_args, from_config, from_cli = parser.parse_args_and_config(
            argv, return_remaining_strings=True, separate_remaining_strings=True
        )
    except ValueError as error:  # GRPOConfig.__post_init__ checks (batch divisibility, ...)
        fail(str(error).strip().splitlines()[0])
    if from_config:
        fail(f"unknown key {from_config[0].lstrip('-')!r} in {argv[argv.index('--config') + 1]}")
    if from_cli:
        fail(f"unknown argument {from_cli[0]!r}")
    return script_args, training_args, model_args


def resolved_config(script_args, training_args, model_args) -> dict:
    from dataclasses import asdict

    return {"script": asdict(script_args), "training": training_args.to_dict(), "model": asdict(model_args)}


def prepare_inputs(script_args, training_args, model_args) -> None:
    """Build the tiny model and the small dataset of the tiny configs when they are absent (main process first)."""
    from grpo.data import generate_dataset_if_missing

    with training_args.main_process_first(desc="preparing the model and dataset", local=True):
        start_from_tiny_model_if_missing(script_args, training_args, model_args)
        generate_dataset_if_missing(script_args)


def start_from_tiny_model_if_missing(script_args, training_args, model_args) -> None:
    """With tiny_model_family: when model_name_or_path holds no model (say, no SFT warm-up has been run), build
    the tiny model (in tiny_model_dir, or at model_name_or_path itself) and train that instead."""
    wanted = model_args.model_name_or_path
    if not script_args.tiny_model_family or os.path.isfile(os.path.join(wanted, "config.json")):
        return
    from models.tiny import build_tiny_model

    folder = script_args.tiny_model_dir or wanted
    if folder == wanted and os.path.exists(wanted):
        return  # never replace a folder that is not ours; loading it says what is wrong
    try:
        build_tiny_model(folder, family=script_args.tiny_model_family, size=script_args.tiny_model_size,
                         seed=training_args.seed)  # reuses a complete folder
    except ValueError as error:  # the folder holds another family or size
        raise ConfigError("tiny_model_dir" if script_args.tiny_model_dir else "model_name_or_path", str(error))
    if folder != wanted:
        logger.warning("no model in %s: starting from the tiny %s model in %s", wanted,
                       script_args.tiny_model_family, folder)
    model_args.model_name_or_path = str(folder)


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
    samples_path = os.path.join(training_args.output_dir, "samples.jsonl")
    # The first reward carries the diagnostics so that they are recorded once per generation.
    funcs[0] = with_diagnostics(funcs[0], script_args.domain, samples_path, script_args.num_samples_to_save,
                                PartialState().is_main_process)
    return funcs


def build_trainer(script_args, training_args, model_args, callbacks_enabled: bool = True):
    """Everything up to `trainer.train()`: returns (trainer, train_dataset)."""
    from grpo.callbacks import CrossModalEvalCallback
    from grpo.data import batch_groups, build_eval_source, build_train_dataset
    from grpo.trainer import CrossModalGRPOTrainer

    train_dataset, source = build_train_dataset(script_args)
    model, processor = load_policy(model_args, training_args)
    peft_config = None
    if model_args.use_peft:
        from models.lora import lora_config_from_args

        peft_config = lora_config_from_args(model_args)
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
    if callbacks_enabled and script_args.cross_modal_eval:
        settings = [(m, script_args.eval_image_fraction if m == "mixed" else None)
                    for m in script_args.eval_modalities]
        callback = CrossModalEvalCallback(
            build_eval_source(script_args), processor, domain=script_args.domain, settings=settings,
            every_steps=script_args.eval_every_steps, max_new_tokens=script_args.eval_max_new_tokens,
            batch_size=script_args.eval_batch_size, output_dir=training_args.output_dir,
            eval_on_start=script_args.cross_modal_eval_on_start, trained_modality=script_args.modality,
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


def main(argv: list[str] | None = None) -> None:
    from grpo.checkpoints import remove_incomplete_checkpoints, resolve_resume
    from grpo.config import validate_script_args
    from models.errors import ModelNotAvailableError

    script_args, training_args, model_args = parse_args(argv)
    logging.basicConfig(level=logging.INFO if training_args.should_log else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        validate_script_args(script_args, training_args, model_args)
        resume = resolve_resume(training_args.resume_from_checkpoint, training_args.output_dir)
        if training_args.resume_from_checkpoint not in (None, False) and resume is None:
            logger.info("no complete checkpoint in %s: starting from scratch", training_args.output_dir)
        prepare_inputs(script_args, training_args, model_args)
        trainer, train_dataset = build_trainer(script_args, training_args, model_args)
    except (ConfigError, ModelNotAvailableError) as error:
        fail(str(error))
    if trainer.accelerator.is_main_process:
        for path in remove_incomplete_checkpoints(training_args.output_dir):
            logger.warning("removed %s: a checkpoint cut short (no trainer_state.json)", path)
        write_provenance(training_args.output_dir,
                         resolved_config(script_args, training_args, model_args), train_dataset)
    trainer.accelerator.wait_for_everyone()
    trainer.train(resume_from_checkpoint=resume)
    save_final(trainer, training_args.output_dir)


if __name__ == "__main__":
    main()
