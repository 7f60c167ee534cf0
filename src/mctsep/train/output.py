"""A stage's output folder: staged and renamed into place, so a crash never leaves half an adapter.

TRL writes its output folder in place; a resumed run trusts whatever adapter folder it finds, so
we train into a temporary folder beside the final one and rename it in only when complete.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from mctsep.core import failpoints
from mctsep.core.atomic import write_json
from mctsep.core.errors import TrainError
from mctsep.train.rows import RowStats

LOG_FILE = "training_log.json"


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
        failpoints.reached("adapter.staged")  # complete, not yet renamed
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


def read_log(adapter: Path) -> dict[str, Any]:
    return json.loads((Path(adapter) / LOG_FILE).read_text())
