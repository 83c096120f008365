"""LoRA settings from TRL's ModelConfig, and saving a trained model as one full, loadable folder."""

from __future__ import annotations

from pathlib import Path

import torch
from peft import LoraConfig, PeftModel
from transformers import AutoModelForImageTextToText, Trainer

# Attention and MLP projections of the language model only: the vision tower and projector stay frozen.
# Matches `model.language_model.layers.N...` (Gemma 3, Qwen-VL) and `model.text_model.layers.N...` (SmolVLM).
LANGUAGE_MODEL_TARGETS = (
    r".*(?:language_model|text_model)(?:\.model)?\.layers\.\d+\."
    r"(?:self_attn\.(?:q_proj|k_proj|v_proj|o_proj)|mlp\.(?:gate_proj|up_proj|down_proj))"
)
ADAPTER_DIR = "adapter"


def lora_config_from_args(model_args) -> LoraConfig | None:
    """peft LoraConfig from TRL's ModelConfig fields; None when `use_peft` is off.

    Unset `lora_target_modules` means the language model's projections (LANGUAGE_MODEL_TARGETS); a list, a
    regex string or "all-linear" given by the user is passed to peft as is.
    """
    if not getattr(model_args, "use_peft", False):
        return None
    targets = getattr(model_args, "lora_target_modules", None) or LANGUAGE_MODEL_TARGETS
    extra = {}
    if getattr(model_args, "lora_target_parameters", None):
        extra["target_parameters"] = model_args.lora_target_parameters
    return LoraConfig(
        task_type=getattr(model_args, "lora_task_type", "CAUSAL_LM"),
        r=getattr(model_args, "lora_r", 16),
        lora_alpha=getattr(model_args, "lora_alpha", 32),
        lora_dropout=getattr(model_args, "lora_dropout", 0.05),
        target_modules=targets,
        bias="none",
        use_rslora=getattr(model_args, "use_rslora", False),
        use_dora=getattr(model_args, "use_dora", False),
        modules_to_save=getattr(model_args, "lora_modules_to_save", None),
        **extra,
    )


def _unwrap(trainer_or_model):
    if isinstance(trainer_or_model, Trainer):
        return trainer_or_model.accelerator.unwrap_model(trainer_or_model.model)
    return trainer_or_model


def _is_main_process(trainer_or_model) -> bool:
    if isinstance(trainer_or_model, Trainer):
        return trainer_or_model.accelerator.is_main_process
    return True


def _is_sharded(trainer_or_model) -> bool:
    """FSDP and ZeRO-3 split the weights over the processes: gathering them takes every process."""
    if not isinstance(trainer_or_model, Trainer):
        return False
    accelerator = trainer_or_model.accelerator
    plugin = getattr(accelerator.state, "deepspeed_plugin", None)
    if plugin is not None and plugin.zero_stage == 3:
        return True
    return accelerator.distributed_type.name == "FSDP"


def _compute_dtype(quantized_model) -> torch.dtype:
    quant = quantized_model.config.quantization_config
    name = quant.get("bnb_4bit_compute_dtype") if isinstance(quant, dict) else quant.bnb_4bit_compute_dtype
    if isinstance(name, torch.dtype):
        return name
    return getattr(torch, str(name or "float32").removeprefix("torch."))


def _merged_full_precision(peft_model: PeftModel, adapter_dir: Path, *, sharded: bool = False):
    """Merge the adapter into a full-precision copy of the base. A 4-bit base is reloaded unquantised, and a
    sharded one (whose weights this process does not hold) reloaded whole: LoRA leaves the base weights as they
    were loaded, so the saved adapter on a fresh copy is the trained model."""
    base = peft_model.get_base_model()
    quantized = getattr(base, "is_loaded_in_4bit", False) or getattr(base, "is_loaded_in_8bit", False)
    if not quantized and not sharded:
        return peft_model.merge_and_unload()
    dtype = _compute_dtype(base) if quantized else base.dtype
    fresh = AutoModelForImageTextToText.from_pretrained(base.name_or_path, dtype=dtype)
    return PeftModel.from_pretrained(fresh, adapter_dir).merge_and_unload()


def save_final_model(trainer_or_model, processor, output_dir) -> Path:
    """Save a full model and its processor in `output_dir`; returns the folder.

    A peft model also keeps its adapter alone in `output_dir/adapter/`, and is merged first (this merges the
    adapter into the model in place: save at the end of training). A 4-bit base is reloaded in its compute
    dtype for the merge, so the saved model is an ordinary full-precision checkpoint. Call it on every process:
    under FSDP and ZeRO-3 all of them take part in gathering the weights, then the main one writes.
    """
    output = Path(output_dir)
    model = _unwrap(trainer_or_model)
    sharded = _is_sharded(trainer_or_model)
    if isinstance(model, PeftModel):
        state_dict = None
        if sharded:  # a collective: every process gathers, only the main one keeps the full tensors
            state_dict = trainer_or_model.accelerator.get_state_dict(trainer_or_model.model_wrapped)
        if _is_main_process(trainer_or_model):
            adapter_dir = output / ADAPTER_DIR
            model.save_pretrained(adapter_dir, **({"state_dict": state_dict} if sharded else {}))
            _merged_full_precision(model, adapter_dir, sharded=sharded).save_pretrained(output)
            processor.save_pretrained(output)
    elif isinstance(trainer_or_model, Trainer):
        trainer_or_model.save_model(str(output))  # gathers sharded (FSDP / ZeRO-3) weights
        if _is_main_process(trainer_or_model):
            processor.save_pretrained(output)
    else:
        model.save_pretrained(output)
        processor.save_pretrained(output)
    return output
