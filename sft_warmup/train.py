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
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the project importable without installing it
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import torch  # noqa: E402
from trl import ModelConfig, SFTConfig, SFTTrainer, TrlParser  # noqa: E402

from models.lora import lora_config_from_args, save_final_model  # noqa: E402
from sft_warmup.config import ScriptArguments  # noqa: E402
from sft_warmup.dataset import build_sft_dataset  # noqa: E402


def ensure_dataset(script_args: ScriptArguments) -> str | None:
    """The dataset folder to read (generated first when asked and absent); None for the official data."""
    if script_args.official:
        return None
    path = Path(script_args.dataset_path)
    if not path.exists() and script_args.generate_data_if_missing:
        from data_gen.generate import generate_dataset

        path.parent.mkdir(parents=True, exist_ok=True)
        size = script_args.image_size or 448
        generate_dataset(script_args.domain, path, train=script_args.train_rows_to_generate,
                         validation=script_args.generate_eval_rows, test=script_args.generate_eval_rows,
                         num_actions=script_args.num_actions, seed=script_args.generate_seed, images="lazy",
                         image_size=size)
    return str(path)


def ensure_model(script_args: ScriptArguments, model_args: ModelConfig) -> str:
    """model_name_or_path, or a tiny model built (once) when it is not set."""
    if model_args.model_name_or_path:
        return model_args.model_name_or_path
    from models.tiny import build_tiny_model

    family, size = script_args.tiny_model_family, script_args.tiny_model_size
    folder = script_args.tiny_model_dir or f"runs/tiny_models/{family}_{size}"
    return str(build_tiny_model(folder, family=family, size=size))


def prepare(script_args: ScriptArguments, training_args: SFTConfig, model_args: ModelConfig):
    """The SFT dataset and the (model, processor) to train; input problems raise one-line errors here."""
    from models.loading import load_model_and_processor, prepare_for_training

    script_args.validate()
    # Under accelerate launch the main process generates and builds; the others then find complete folders.
    with training_args.main_process_first(desc="preparing the dataset", local=True):
        dataset_path = ensure_dataset(script_args)
    if script_args.task == "perception":
        from sft_warmup.dataset import build_perception_dataset

        dataset = build_perception_dataset(script_args.domain, dataset_path=dataset_path,
                                           num_actions=script_args.num_actions,
                                           num_demonstrations=script_args.num_demonstrations,
                                           image_size=script_args.image_size)
    else:
        dataset = build_sft_dataset(
            script_args.domain, dataset_path=dataset_path, num_actions=script_args.num_actions,
            num_demonstrations=script_args.num_demonstrations, demo_style=script_args.demo_style,
            modality=script_args.modality, image_fraction=script_args.image_fraction,
            image_size=script_args.image_size, min_num_actions=script_args.min_num_actions,
        )
    with training_args.main_process_first(desc="preparing the model", local=True):
        model_path = ensure_model(script_args, model_args)
    model_args.model_name_or_path = model_path  # run_info.json records the model actually trained
    revision = None if model_args.model_revision == "main" else model_args.model_revision
    model, processor = load_model_and_processor(
        model_path, dtype=model_args.dtype or "auto",
        attn_implementation=model_args.attn_implementation, trust_remote_code=training_args.trust_remote_code,
        load_in_4bit=model_args.load_in_4bit, revision=revision,
    )
    if model_args.load_in_4bit:
        model = prepare_for_training(model, gradient_checkpointing=training_args.gradient_checkpointing)
    return dataset, model, processor


def train(script_args: ScriptArguments, training_args: SFTConfig, model_args: ModelConfig, prepared=None) -> str:
    """Run SFT and save the final model; returns output_dir."""
    if not torch.cuda.is_available() and (training_args.bf16 or training_args.fp16):
        training_args.bf16 = training_args.fp16 = False  # mixed precision is a GPU setting here
    dataset, model, processor = prepared or prepare(script_args, training_args, model_args)
    if training_args.process_index == 0:
        from dataclasses import asdict

        from common.run_info import write_run_info

        config = {"script": asdict(script_args), "training": training_args.to_dict(), "model": asdict(model_args)}
        write_run_info(training_args.output_dir, config, dataset=dataset)  # what produced the warmed-up model
    trainer = SFTTrainer(model=model, args=training_args, train_dataset=dataset, processing_class=processor,
                         peft_config=lora_config_from_args(model_args))
    if script_args.stop_at_accuracy is not None:
        from sft_warmup.early_stop import AccuracyStop

        dataset_path = None if script_args.official else script_args.dataset_path
        stop = AccuracyStop.from_script_args(script_args, processor, dataset_path, training_args.output_dir)
        trainer.add_callback(stop.bind(trainer))
    trainer.train()
    save_final_model(trainer, processor, training_args.output_dir)
    if trainer.is_world_process_zero():  # the loss curve, also when no checkpoint was written or training stopped early
        trainer.state.save_to_json(os.path.join(training_args.output_dir, "trainer_state.json"))
    return training_args.output_dir


def _raise(message: str):
    raise ValueError(message)


def parse_args(argv: list[str] | None = None) -> tuple[ScriptArguments, SFTConfig, ModelConfig]:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not torch.cuda.is_available():
        argv += ["--bf16", "false"]  # SFTConfig refuses bf16 without a GPU; the last value given wins
    parser = TrlParser((ScriptArguments, SFTConfig, ModelConfig))
    parser.error = _raise  # argparse's own errors (bad values) as one line, not the usage of ~300 fields
    script_args, training_args, model_args = parser.parse_args_and_config(argv)
    script_args.validate()
    return script_args, training_args, model_args


def main(argv: list[str] | None = None) -> int:
    from data_gen.errors import DataGenError
    from models.errors import ModelNotAvailableError

    try:
        script_args, training_args, model_args = parse_args(argv)
        prepared = prepare(script_args, training_args, model_args)
    except (DataGenError, ModelNotAvailableError, ValueError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    train(script_args, training_args, model_args, prepared)
    return 0


if __name__ == "__main__":
    sys.exit(main())
