"""What SFT and DPO share: row checks, long-row handling, model loading, the atomic output folder.

Everything here exists because TRL either does not do it or does it in a way that hurts us:
TRL validates rows late, with stack traces; its only truncation keeps the start of a sequence,
which for our rows cuts off the very action being trained; and its output folder is written in
place, so a crash could leave half an adapter where a resumed run would trust it.
"""

from __future__ import annotations

import mctsep.core.offline  # noqa: F401  (first: no network for transformers / huggingface_hub)

# isort: split

import gc
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import torch
from transformers import (
    AutoModelForCausalLM,
    AutoTokenizer,
    PreTrainedModel,
    PreTrainedTokenizerBase,
    TrainerCallback,
)

import mctsep.policy.backends.hf.loading as loading
from mctsep.config import TrainConfig
from mctsep.core.atomic import write_json
from mctsep.core.errors import TrainError  # noqa: F401  (re-exported)
from mctsep.policy.base import PolicyError

log = logging.getLogger(__name__)

Message = dict[str, str]
LOG_FILE = "training_log.json"
_ROLES = {"system", "user", "assistant"}




@dataclass
class RowStats:
    total: int = 0
    trimmed: int = 0  # prompt history shortened to fit max_length
    dropped: int = 0  # too long even without history, or long_rows="drop"
    longest: int = 0  # tokens of the longest row kept


@dataclass
class TrainResult:
    """One finished stage: where its adapter is and what the training log says."""

    adapter: Path
    log_path: Path
    steps: int
    losses: list[float]
    rows: RowStats
    metrics: dict[str, float] = field(default_factory=dict)  # TRL's final train_* numbers
    log_history: list[dict[str, Any]] = field(default_factory=list)


# -- rows -------------------------------------------------------------------------------------


def check_messages(value: Any, where: str, *, assistant_only: bool = False) -> list[Message]:
    if not isinstance(value, list) or not value:
        raise TrainError(f"{where} must be a non-empty list of chat messages")
    for i, msg in enumerate(value):
        if (
            not isinstance(msg, dict)
            or msg.get("role") not in _ROLES
            or not isinstance(msg.get("content"), str)
        ):
            raise TrainError(
                f"{where}[{i}] must be {{'role': system|user|assistant, 'content': str}}, "
                f"got {str(msg)[:80]}"
            )
        if assistant_only and msg["role"] != "assistant":
            raise TrainError(f"{where}[{i}] must be an assistant message, got role {msg['role']}")
    return [{"role": m["role"], "content": m["content"]} for m in value]


def require_rows(rows: Sequence[Any], kind: str) -> None:
    if not isinstance(rows, Sequence) or isinstance(rows, str | bytes):
        raise TrainError(f"{kind} rows must be a list of dicts, got {type(rows).__name__}")
    if not rows:
        raise TrainError(f"no {kind} rows to train on (the dataset is empty)")
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise TrainError(f"{kind} row {i} is a {type(row).__name__}, not a dict")


# -- tokens -------------------------------------------------------------------------------------


def chat_ids(
    tokenizer: PreTrainedTokenizerBase, messages: list[Message], generation_prompt: bool = False
) -> list[int]:
    """Token ids of a conversation, exactly as TRL's dataset preparation computes them."""
    out = tokenizer.apply_chat_template(
        messages, tokenize=True, return_dict=True, add_generation_prompt=generation_prompt
    )
    return list(out["input_ids"])


def common_prefix(a: Sequence[int], b: Sequence[int]) -> int:
    n = 0
    for x, y in zip(a, b, strict=False):
        if x != y:
            break
        n += 1
    return n


def _history_span(prompt: list[Message]) -> tuple[int, int]:
    """[lo, hi) of the (assistant, user) turns between the first user turn and the last turn."""
    first_user = next((i for i, m in enumerate(prompt) if m["role"] == "user"), len(prompt))
    return first_user + 1, len(prompt) - 1


def trim_history(prompt: list[Message]) -> list[Message] | None:
    """The prompt without its oldest (assistant, user) pair, or None when none is left.

    Same layout as ``policy.prompts.messages(..., history_window=N)``: system, first observation
    (it states the goal), the most recent pairs, and the last user turn with the candidates.
    """
    lo, hi = _history_span(prompt)
    if hi - lo < 2 or prompt[lo]["role"] != "assistant":
        return None
    return prompt[:lo] + prompt[lo + 2 :]


def fit_prompt_rows(
    rows: list[dict[str, Any]],
    length: Callable[[list[Message], dict[str, Any]], int],  # tokens of the row with a prompt
    config: TrainConfig,
    kind: str,
) -> tuple[list[dict[str, Any]], RowStats]:
    """Rows whose longest sequence fits config.max_length, per config.long_rows."""
    stats = RowStats(total=len(rows))
    kept = []
    for i, row in enumerate(rows):
        prompt = row["prompt"]
        n = length(prompt, row)
        if n > config.max_length:
            if config.long_rows == "error":
                raise TrainError(
                    f"{kind} row {i} has {n} tokens, more than train.max_length="
                    f"{config.max_length} (set train.long_rows to trim_history or drop, or raise "
                    f"max_length)"
                )
            if config.long_rows == "trim_history":
                while n > config.max_length and (shorter := trim_history(prompt)) is not None:
                    prompt = shorter
                    n = length(prompt, row)
            if n > config.max_length:
                stats.dropped += 1
                continue
            stats.trimmed += 1
            row = {**row, "prompt": prompt}
        stats.longest = max(stats.longest, n)
        kept.append(row)
    report_fit(stats, config, kind)
    return kept, stats


def report_fit(stats: RowStats, config: TrainConfig, kind: str) -> None:
    if stats.trimmed or stats.dropped:
        log.warning(
            "%s: %d of %d rows exceed max_length=%d: %d trimmed (oldest history turns removed), "
            "%d dropped",
            kind, stats.trimmed + stats.dropped, stats.total, config.max_length,
            stats.trimmed, stats.dropped,
        )
    if stats.dropped == stats.total:
        raise TrainError(
            f"every {kind} row is longer than train.max_length={config.max_length} tokens: "
            f"raise max_length"
        )


# -- models -------------------------------------------------------------------------------------


def resolve_base(base_model: str | Path | None) -> Path:
    try:
        return loading.resolve_model_path(base_model)
    except PolicyError as exc:
        raise TrainError(f"base model: {exc}") from exc


def device_and_dtype(config: TrainConfig) -> tuple[torch.device, torch.dtype]:
    try:
        device = loading.resolve_device(config.device)
        return device, loading.resolve_dtype(config.dtype, device)
    except PolicyError as exc:
        raise TrainError(f"train.device: {exc}") from exc


def load_tokenizer(path: Path) -> PreTrainedTokenizerBase:
    try:
        tokenizer = AutoTokenizer.from_pretrained(path, local_files_only=True)
    except (OSError, ValueError, KeyError) as exc:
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
    except (OSError, ValueError, KeyError) as exc:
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


def trainer_args(config: TrainConfig, work: Path, device: torch.device, dtype: torch.dtype,
                 learning_rate: float, epochs: float | None = None) -> dict[str, Any]:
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
        "save_strategy": "no",  # the only thing written is the final adapter, by us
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


# -- output -------------------------------------------------------------------------------------


@contextmanager
def staged_dir(out: Path) -> Iterator[Path]:
    """A fresh folder next to ``out``, renamed to ``out`` on success and deleted on failure.

    An existing ``out`` is replaced: moved aside, the new folder renamed in, the old one deleted.
    A crash between the two renames leaves no ``out``, never a half-written one.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        yield stage
        old = None
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            shutil.rmtree(old, ignore_errors=True)
            out.rename(old)
        stage.rename(out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def save_adapter(model: Any, folder: Path, adapter_name: str = "default") -> None:
    """Write one PEFT adapter's files (adapter_config.json, adapter_model.safetensors) to folder.

    PEFT saves a non-default adapter into a subfolder named after it; flatten that.
    """
    model.save_pretrained(str(folder), selected_adapters=[adapter_name], safe_serialization=True)
    if adapter_name != "default":
        sub = folder / adapter_name
        for item in sub.iterdir():
            item.rename(folder / item.name)
        sub.rmdir()
    if not (folder / "adapter_model.safetensors").is_file():
        raise TrainError(f"PEFT wrote no adapter_model.safetensors into {folder}")


def finish(
    trainer: Any,
    folder: Path,
    final: Path,
    stage: Literal["sft", "dpo"],
    info: dict[str, Any],
    stats: RowStats,
) -> TrainResult:
    """Write the training log next to the adapter files; the result points at the final path."""
    history = list(trainer.state.log_history)
    losses = [float(e["loss"]) for e in history if "loss" in e]
    metrics = {k: float(v) for e in history for k, v in e.items() if k.startswith("train_")}
    record = {
        "stage": stage,
        **info,
        "rows": vars(stats),
        "global_step": trainer.state.global_step,
        "log_history": history,
    }
    write_json(folder / LOG_FILE, record, indent=1)
    return TrainResult(
        adapter=final,
        log_path=final / LOG_FILE,
        steps=trainer.state.global_step,
        losses=losses,
        rows=stats,
        metrics=metrics,
        log_history=history,
    )


def release(*objects: Any) -> None:
    """Drop the last references the caller passed in and return their memory (GPU included)."""
    del objects
    gc.collect()
    if torch.cuda.is_available():
        torch.cuda.empty_cache()


def read_log(adapter: Path) -> dict[str, Any]:
    return json.loads((Path(adapter) / LOG_FILE).read_text())


def callbacks_list(callbacks: Sequence[TrainerCallback] | None) -> list[TrainerCallback] | None:
    return list(callbacks) if callbacks else None
