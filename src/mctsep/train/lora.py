"""The base model, its tokenizer and the LoRA adapter a stage trains, with errors that say why.

A vision-language base model (``train.vision.is_vision_model``: Qwen2-VL, ...) loads as an
image-text-to-text model with its processor in place of the tokenizer; TRL takes either as the
processing class and picks its collators by it.
"""

from __future__ import annotations

import mctsep.core.offline  # noqa: F401  (first: no network for transformers / huggingface_hub)

# isort: split

from pathlib import Path
from typing import Any

import torch
from transformers import (
    AutoModelForCausalLM,
    AutoModelForImageTextToText,
    AutoTokenizer,
    PreTrainedModel,
    PreTrainedTokenizerBase,
)

import mctsep.policy.backends.hf.loading as loading
from mctsep.config import TrainConfig
from mctsep.core.errors import PolicyError, TrainError
from mctsep.train import vision


def resolve_base(base_model: str | Path | None) -> Path:
    try:
        return loading.resolve_model_path(base_model)
    except PolicyError as exc:
        raise TrainError(f"base model: {exc}") from exc


def device_and_dtype(config: TrainConfig) -> tuple[torch.device, torch.dtype]:
    try:
        device = loading.resolve_device(config.device)
        return device, loading.resolve_dtype(config.dtype, device, inference=False)
    except PolicyError as exc:
        raise TrainError(f"train.device: {exc}") from exc


def base_device_dtype_tokenizer(
    base_model: str | Path | None, config: TrainConfig
) -> tuple[Path, torch.device, torch.dtype, Any]:
    """What both trainers resolve first, each step's error naming the setting to fix; the
    last is the tokenizer, or a vision-language model's processor."""
    base = resolve_base(base_model)
    device, dtype = device_and_dtype(config)
    processing = vision.load_processor(base) if vision.is_vision_model(base) else \
        load_tokenizer(base)
    return base, device, dtype, processing


def load_tokenizer(path: Path) -> PreTrainedTokenizerBase:
    try:
        tokenizer = AutoTokenizer.from_pretrained(path, local_files_only=True)
    except loading.MODEL_FOLDER_ERRORS as exc:
        reason = loading._first_line(exc)
        raise TrainError(f"cannot load the tokenizer of {path}: {reason}") from exc
    if not getattr(tokenizer, "chat_template", None):
        raise TrainError(f"{path} has no chat template: train an instruct model that has one")
    if tokenizer.pad_token is None:
        tokenizer.pad_token = tokenizer.eos_token
    return tokenizer


def load_base(path: Path, dtype: torch.dtype) -> PreTrainedModel:
    """The base model to train: a causal LM, or an image-text-to-text model."""
    visual = vision.is_vision_model(path)
    network = AutoModelForImageTextToText if visual else AutoModelForCausalLM
    what = "a vision-language model" if visual else "a causal language model"
    try:
        return network.from_pretrained(path, dtype=dtype, local_files_only=True)
    except loading.MODEL_FOLDER_ERRORS as exc:
        raise TrainError(f"cannot load {path} as {what}: {loading._first_line(exc)}") from exc


def check_adapter_dir(adapter: Path, model: PreTrainedModel, base: Path) -> None:
    try:
        loading.check_adapter(adapter, model, base)
    except PolicyError as exc:
        raise TrainError(str(exc)) from exc


def lora_config(config: TrainConfig, exclude: str | None = None) -> Any:
    """A rank-``lora_rank`` LoRA on every linear layer but those ``exclude`` matches (a
    vision-language model's vision tower: ``vision.language_only``)."""
    from peft import LoraConfig

    return LoraConfig(
        r=config.lora_rank,
        lora_alpha=config.lora_alpha,
        lora_dropout=config.lora_dropout,
        target_modules="all-linear",
        exclude_modules=exclude,
        task_type="CAUSAL_LM",
    )
