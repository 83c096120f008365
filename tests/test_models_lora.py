import json

import pytest
import torch
from peft import get_peft_model
from trl import ModelConfig

from models.lora import ADAPTER_DIR, lora_config_from_args, save_final_model
from models.loading import load_model_and_processor, prepare_for_training


def _batch(processor):
    return processor.tokenizer(["FINAL ANSWER: 3", "Move 1: 1 swap 2, ball under shell 1"], return_tensors="pt",
                               padding=True)


def _lora_modules(model):
    return [name for name, _ in model.named_modules() if name.endswith(".lora_A")]


def test_no_peft_means_no_config():
    assert lora_config_from_args(ModelConfig(use_peft=False)) is None


def test_default_targets_are_the_language_model_only(tiny_model_factory):
    args = ModelConfig(use_peft=True, lora_r=4, lora_alpha=8, lora_dropout=0.0)
    config = lora_config_from_args(args)
    assert (config.r, config.lora_alpha, config.lora_dropout) == (4, 8, 0.0)
    for family in ("gemma3", "smolvlm"):
        model, _ = load_model_and_processor(str(tiny_model_factory(family)))
        config = lora_config_from_args(args)
        names = _lora_modules(get_peft_model(model, config))
        assert len(names) == 7 * model.config.text_config.num_hidden_layers
        assert all(("language_model" in n or "text_model" in n) for n in names)


def test_explicit_targets_are_kept():
    config = lora_config_from_args(ModelConfig(use_peft=True, lora_target_modules=["q_proj", "v_proj"]))
    assert set(config.target_modules) == {"q_proj", "v_proj"}


def _train_step(model, processor):
    batch = _batch(processor)
    optimizer = torch.optim.SGD([p for p in model.parameters() if p.requires_grad], lr=0.5)
    loss = model(**batch, labels=batch["input_ids"]).loss
    loss.backward()
    grads = {n: p.grad.abs().sum().item() for n, p in model.named_parameters() if "lora_B" in n and p.grad is not None}
    optimizer.step()
    optimizer.zero_grad()
    return grads


def test_lora_save_merges_into_a_full_model_and_keeps_the_adapter(tiny_gemma3_dir, tmp_path):
    torch.manual_seed(0)
    model, processor = load_model_and_processor(str(tiny_gemma3_dir))
    config = lora_config_from_args(ModelConfig(use_peft=True, lora_r=4, lora_alpha=8, lora_dropout=0.0))
    model = get_peft_model(model, config)
    assert all(v > 0 for v in _train_step(model.train(), processor).values())
    batch = _batch(processor)
    with torch.no_grad():
        expected = model.eval()(**batch).logits

    out = save_final_model(model, processor, tmp_path / "final")
    assert (out / ADAPTER_DIR / "adapter_config.json").is_file()
    assert not (out / "adapter_config.json").exists()
    reloaded, reprocessor = load_model_and_processor(str(out))
    assert not _lora_modules(reloaded)
    with torch.no_grad():
        torch.testing.assert_close(reloaded.eval()(**_batch(reprocessor)).logits, expected, atol=1e-4, rtol=1e-4)


def test_full_model_save_without_peft(tiny_gemma3_dir, tmp_path):
    model, processor = load_model_and_processor(str(tiny_gemma3_dir))
    out = save_final_model(model, processor, tmp_path / "full")
    assert not (out / ADAPTER_DIR).exists()
    reloaded, _ = load_model_and_processor(str(out))
    with torch.no_grad():
        assert torch.equal(model.eval()(**_batch(processor)).logits, reloaded.eval()(**_batch(processor)).logits)


def test_qlora_4bit_trains_and_saves_full_precision(tiny_gemma3_dir, tmp_path):
    pytest.importorskip("bitsandbytes")
    torch.manual_seed(0)
    model, processor = load_model_and_processor(str(tiny_gemma3_dir), load_in_4bit=True)
    assert model.is_loaded_in_4bit
    model = prepare_for_training(model)  # before any forward pass: see models.loading
    config = lora_config_from_args(ModelConfig(use_peft=True, lora_r=4, lora_alpha=8, lora_dropout=0.0))
    model = get_peft_model(model, config)
    grads = _train_step(model, processor)
    assert grads and all(v > 0 for v in grads.values())

    out = save_final_model(model, processor, tmp_path / "final")
    saved = json.loads((out / "config.json").read_text())
    assert "quantization_config" not in saved
    reloaded, _ = load_model_and_processor(str(out))
    assert not getattr(reloaded, "is_loaded_in_4bit", False)
    with torch.no_grad():
        assert torch.isfinite(reloaded.eval()(**_batch(processor)).logits).all()
