"""A tiny randomly initialised Qwen2-VL with a processor built offline, saved as a model folder.

No vision-language weights exist offline, so the vlm backend's tests (and later the training and
pipeline tests of the visual agent) build one: SmolLM2's tokenizer (the one HFPolicy loads:
``resolve_model_path(None)``) with Qwen2-VL's vision tokens added, Qwen2-VL's chat template
(which renders image parts), Qwen2-VL's image processor with a small pixel budget (a 224 x 224
BabyAI frame becomes 112 x 112: 64 patches, 16 image tokens), and a Qwen2VLConfig of two text
layers, hidden size 32, and a one-block vision tower. The folder is what ``save_pretrained``
writes, minus the video processor (it needs torchvision, which mctsep does not install:
``policy.backends.vlm.loading``), so the factory loads it like any local model folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

VISION_TOKENS = ("<|vision_start|>", "<|image_pad|>", "<|vision_end|>", "<|video_pad|>")

# Qwen2-VL-Instruct's chat template (ChatML; an image part is
# <|vision_start|><|image_pad|><|vision_end|>, which the processor expands), without its video
# branch and "Picture N:" labels.
QWEN2_VL_TEMPLATE = (
    "{% for message in messages %}{% if loop.first and message['role'] != 'system' %}"
    "<|im_start|>system\nYou are a helpful assistant.<|im_end|>\n{% endif %}"
    "<|im_start|>{{ message['role'] }}\n{% if message['content'] is string %}"
    "{{ message['content'] }}<|im_end|>\n{% else %}{% for content in message['content'] %}"
    "{% if content['type'] == 'image' or 'image' in content or 'image_url' in content %}"
    "<|vision_start|><|image_pad|><|vision_end|>{% elif 'text' in content %}"
    "{{ content['text'] }}{% endif %}{% endfor %}<|im_end|>\n{% endif %}{% endfor %}"
    "{% if add_generation_prompt %}<|im_start|>assistant\n{% endif %}"
)
MAX_PIXELS = 112 * 112


def tiny_vlm_tokenizer():
    """SmolLM2's tokenizer with Qwen2-VL's vision tokens and chat template."""
    from transformers import AutoTokenizer

    from mctsep.policy.backends.hf.loading import resolve_model_path

    tokenizer = AutoTokenizer.from_pretrained(resolve_model_path(None), local_files_only=True)
    tokenizer.add_special_tokens({"additional_special_tokens": list(VISION_TOKENS)})
    tokenizer.chat_template = QWEN2_VL_TEMPLATE
    return tokenizer


def tiny_qwen2_vl(tokenizer, seed: int = 0, hidden: int = 32):
    """A random Qwen2-VL over ``tokenizer`` (float32, eval mode); a wide init range makes its
    next-token distributions peaked, so candidates are told apart."""
    from transformers import Qwen2VLConfig, Qwen2VLForConditionalGeneration

    ids = dict(zip(VISION_TOKENS, tokenizer.convert_tokens_to_ids(list(VISION_TOKENS)),
                   strict=True))
    config = Qwen2VLConfig(
        text_config={
            "vocab_size": len(tokenizer), "hidden_size": hidden,
            "intermediate_size": 2 * hidden, "num_hidden_layers": 2, "num_attention_heads": 4,
            "num_key_value_heads": 2, "max_position_embeddings": 4096,
            # M-RoPE: the head's 4 frequency pairs split 2/1/1 over (temporal, height, width)
            "rope_parameters": {"rope_type": "default", "rope_theta": 10000.0,
                                "mrope_section": [2, 1, 1]},
            "initializer_range": 0.3, "pad_token_id": tokenizer.pad_token_id,
            "bos_token_id": None, "eos_token_id": tokenizer.convert_tokens_to_ids("<|im_end|>"),
        },
        vision_config={"depth": 1, "embed_dim": 32, "hidden_size": hidden, "num_heads": 2,
                       "mlp_ratio": 2, "patch_size": 14, "spatial_merge_size": 2,
                       "temporal_patch_size": 2, "initializer_range": 0.3},
        image_token_id=ids["<|image_pad|>"], video_token_id=ids["<|video_pad|>"],
        vision_start_token_id=ids["<|vision_start|>"], vision_end_token_id=ids["<|vision_end|>"],
    )
    torch.manual_seed(seed)
    return Qwen2VLForConditionalGeneration(config).eval()


def build_tiny_vlm(folder: Path, seed: int = 0) -> Path:
    """Write the tiny Qwen2-VL and its processor's parts to ``folder``; returns it."""
    from transformers import Qwen2VLImageProcessorPil

    folder.mkdir(parents=True, exist_ok=True)
    tokenizer = tiny_vlm_tokenizer()
    tiny_qwen2_vl(tokenizer, seed).save_pretrained(folder)
    tokenizer.save_pretrained(folder)
    Qwen2VLImageProcessorPil(max_pixels=MAX_PIXELS).save_pretrained(folder)
    (folder / "chat_template.jinja").write_text(QWEN2_VL_TEMPLATE, encoding="utf-8")
    (folder / "processor_config.json").write_text(
        json.dumps({"processor_class": "Qwen2VLProcessor"}), encoding="utf-8")
    return folder


def frames(count: int, seed: int = 0, size: int = 224):
    """``count`` random RGB frames (H x W x 3 uint8), all different."""
    import numpy as np

    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (size, size, 3), dtype=np.uint8) for _ in range(count)]
