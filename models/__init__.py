"""Model loading (any Hugging Face VLM), tiny offline VLMs for tests and the demo, LoRA helpers.

Public entry points: `models.loading.load_model_and_processor`, `models.tiny.build_tiny_model`,
`models.lora.lora_config_from_args`, `models.lora.save_final_model`, `models.errors.ModelNotAvailableError`.
"""
