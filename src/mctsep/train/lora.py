"""The base model, its tokenizer and the LoRA adapter a stage trains, with errors that say why."""

from __future__ import annotations

import mctsep.core.offline  # noqa: F401  (first: no network for transformers / huggingface_hub)

# isort: split

from pathlib import Path
from typing import Any

import torch
from transformers import (
    AutoModelForCausalLM,
    AutoTokenizer,
    PreTrainedModel,
    PreTrainedTokenizerBase,
)

import mctsep.policy.backends.hf.loading as loading
from mctsep.config import TrainConfig
from mctsep.core.errors import PolicyError, TrainError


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
) -> tuple[Path, torch.device, torch.dtype, PreTrainedTokenizerBase]:
    """What both trainers resolve first, each step's error naming the setting to fix."""
    base = resolve_base(base_model)
    device, dtype = device_and_dtype(config)
    return base, device, dtype, load_tokenizer(base)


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
    try:
        return AutoModelForCausalLM.from_pretrained(path, dtype=dtype, local_files_only=True)
    except loading.MODEL_FOLDER_ERRORS as exc:
        raise TrainError(
            f"cannot load {path} as a causal language model: {loading._first_line(exc)}"
        ) from exc


def check_adapter_dir(adapter: Path, model: PreTrainedModel, base: Path) -> None:
    try:
        loading.check_adapter(adapter, model, base)
    except PolicyError as exc:
        raise TrainError(str(exc)) from exc


def lora_config(config: TrainConfig) -> Any:
    from peft import LoraConfig

    return LoraConfig(
        r=config.lora_rank,
        lora_alpha=config.lora_alpha,
        lora_dropout=config.lora_dropout,
        target_modules="all-linear",
        task_type="CAUSAL_LM",
    )
