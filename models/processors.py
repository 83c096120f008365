"""Image-only processors for families whose stock processor also builds a video processor.

The stock Qwen2.5-VL, Qwen3-VL and SmolVLM processors load a video processor, which needs torchvision; the
project only feeds images, so these subclasses leave video out and keep everything else of the parent class.
A saved folder names them in `processor_config.json` (`processor_class`); `register_processors()` makes
`AutoProcessor.from_pretrained` find them.
"""

from __future__ import annotations

from transformers import AutoProcessor, Qwen2_5_VLConfig, Qwen3VLConfig, SmolVLMConfig
from transformers.processing_utils import ProcessorMixin
from transformers.models.qwen2_5_vl.processing_qwen2_5_vl import Qwen2_5_VLProcessor
from transformers.models.qwen3_vl.processing_qwen3_vl import Qwen3VLProcessor
from transformers.models.smolvlm.processing_smolvlm import SmolVLMProcessor


class Qwen2_5_VLImageOnlyProcessor(Qwen2_5_VLProcessor):
    def __init__(self, image_processor=None, tokenizer=None, chat_template=None, **kwargs):
        super().__init__(image_processor, tokenizer, None, chat_template=chat_template, **kwargs)


class Qwen3VLImageOnlyProcessor(Qwen3VLProcessor):
    def __init__(self, image_processor=None, tokenizer=None, chat_template=None, **kwargs):
        super().__init__(image_processor, tokenizer, None, chat_template=chat_template, **kwargs)


class SmolVLMImageOnlyProcessor(SmolVLMProcessor):
    def __init__(self, image_processor, tokenizer, image_seq_len: int = 169, chat_template=None, **kwargs):
        super().__init__(
            image_processor, tokenizer, None, image_seq_len=image_seq_len, chat_template=chat_template, **kwargs
        )

    def apply_chat_template(self, conversation, chat_template=None, **kwargs):
        # SmolVLMProcessor's override only adds video frame-sampling defaults read off the video processor.
        return ProcessorMixin.apply_chat_template(self, conversation, chat_template, **kwargs)


# model_type -> the image-only processor used for it when torchvision is missing
IMAGE_ONLY_PROCESSORS = {
    "qwen2_5_vl": Qwen2_5_VLImageOnlyProcessor,
    "qwen3_vl": Qwen3VLImageOnlyProcessor,
    "smolvlm": SmolVLMImageOnlyProcessor,
}
_CONFIGS = {"qwen2_5_vl": Qwen2_5_VLConfig, "qwen3_vl": Qwen3VLConfig, "smolvlm": SmolVLMConfig}


def register_processors() -> None:
    """Make the image-only classes known to `AutoProcessor` (idempotent)."""
    for model_type, processor_class in IMAGE_ONLY_PROCESSORS.items():
        AutoProcessor.register(_CONFIGS[model_type], processor_class, exist_ok=True)
