"""What the SFT and DPO trainers share: TrainingArguments, threads, quiet output, freeing memory."""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch

from mctsep.config import TrainConfig


def trainer_args(
    config: TrainConfig,
    work: Path,
    device: torch.device,
    dtype: torch.dtype,
    learning_rate: float,
    epochs: float | None = None,
) -> dict[str, Any]:
    """The TrainingArguments both stages share (TRL's SFTConfig / DPOConfig take them all)."""
    return {
        "output_dir": str(work),
        "num_train_epochs": epochs or config.epochs,
        "max_steps": config.max_steps or -1,
        "per_device_train_batch_size": config.batch_size,
        "gradient_accumulation_steps": config.grad_accum,
        "learning_rate": learning_rate,
        "lr_scheduler_type": config.lr_scheduler,
        "warmup_steps": config.warmup_ratio,  # a float in [0, 1) is a ratio (transformers 5)
        "logging_steps": config.logging_steps,
        # transformers 5 renamed gradient_checkpointing (TRL's SFT/DPO configs still read that
        # name, which mirrors this one)
        "activation_checkpointing": config.gradient_checkpointing,
        "max_length": config.max_length,
        "seed": config.seed,
        # TRL defaults bf16 to True; on CPU, or with float32 weights, train in float32.
        "bf16": dtype == torch.bfloat16,
        "fp16": False,
        "use_cpu": device.type == "cpu",
        # the final adapter is written by us; train.checkpoint_steps adds resumable states
        # outside the staged output (train/checkpoints.py overrides output_dir and this)
        "save_strategy": "no",
        "report_to": "none",
        "disable_tqdm": True,
        "dataloader_num_workers": 0,
        "dataset_num_proc": None,
    }


@contextmanager
def quiet_threads(n: int | None) -> Iterator[None]:
    """Train with ``n`` CPU threads (None: as set) and without datasets' progress bars."""
    import datasets

    bars_were_on = datasets.is_progress_bar_enabled()
    datasets.disable_progress_bars()
    before = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)
        if bars_were_on:
            datasets.enable_progress_bars()


def quiet(trainer: Any) -> Any:
    """Drop the Trainer's stdout printer (disable_tqdm=True adds it); callers pass callbacks."""
    from transformers.trainer_callback import PrinterCallback

    trainer.remove_callback(PrinterCallback)
    return trainer


def release(*objects: Any) -> None:
    """Drop the last references the caller passed in and return their memory (GPU included)."""
    del objects
    gc.collect()
    if torch.cuda.is_available():
        torch.cuda.empty_cache()
