"""Resumable training: a stage killed part-way goes on from its last checkpoint, not from step 0.

On a CPU a training stage takes up to an hour and a half, longer than what is left of a working
session when it starts; without checkpoints every interrupted stage starts over. The Trainer
saves its state (adapter, optimizer, scheduler, RNG, step) every ``train.checkpoint_steps``
optimizer steps into ``.<out>.checkpoints-<digest>/`` beside the stage's output folder, and
resumes from the newest one. The digest names what the stage trains on (rows, training config,
base model, initial adapter): a checkpoint of other inputs is deleted, never resumed. The folder
is removed once the stage's adapter is in place, or when the stage fails before its first save.
Run archives leave it out (dot folders): a stage resumes on the machine that checkpointed it.

Hand-written around the Trainer's own ``save_strategy`` / ``resume_from_checkpoint`` only for
the three things it does not do: a stable folder outside the staged output, the input check,
and no checkpoint of the last step (resumed from there, the Trainer trains one step more).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from transformers import TrainerCallback

from mctsep.config import TrainConfig

# Fields that change how a stage is run, never what it trains (a checkpoint of them is valid).
_NOT_INPUTS = {"checkpoint_steps", "threads", "logging_steps", "dpo_shared_prompt"}


@dataclass(frozen=True)
class Checkpoints:
    """Where a stage keeps its checkpoints (None: checkpoints are off), and the one it resumes
    from (None: step 0)."""

    folder: Path | None
    resume_from: str | None
    every: int | None = None

    def trainer_args(self) -> dict[str, Any]:
        """TrainingArguments that save into ``folder`` (none: trainer_setup's save nothing)."""
        if self.folder is None:
            return {}
        return {"output_dir": str(self.folder), "save_strategy": "steps",
                "save_steps": self.every, "save_total_limit": 1}

    def callbacks(self, given: Sequence[TrainerCallback] | None) -> list[TrainerCallback] | None:
        """The Trainer's callbacks: ``given``, and with checkpoints on, the one that keeps the
        last step out of them."""
        found = [*(given or ()), *([_NoLastStepCheckpoint()] if self.folder else [])]
        return found or None

    @contextmanager
    def kept_until_done(self) -> Iterator[None]:
        """Around a stage: on success the checkpoints go; on failure they stay where one is
        complete (the stage resumes from it), else they go too (nothing half-written stays)."""
        if self.folder is None:
            yield
            return
        try:
            yield
        except BaseException:
            if _last_complete(self.folder) is None:
                shutil.rmtree(self.folder, ignore_errors=True)
            raise
        shutil.rmtree(self.folder, ignore_errors=True)


class _NoLastStepCheckpoint(TrainerCallback):
    """Vetoes the checkpoint the Trainer saves at the last step (``save_strategy: steps`` always
    saves there). A Trainer resumed from its last step trains one step more wherever that step
    falls inside an epoch: ``on_train_begin`` clears the restored ``should_training_stop`` and
    the stop is checked only after a step. A stage killed after its last step resumes from the
    checkpoint before, at the cost of the steps between."""

    def on_step_end(self, args: Any, state: Any, control: Any, **kwargs: Any) -> Any:
        if state.global_step >= state.max_steps:
            control.should_save = False
        return control


def for_stage(out: Path, rows: Sequence[Any], config: TrainConfig, **inputs: Any) -> Checkpoints:
    """The checkpoints of the stage writing ``out`` (SFT or DPO); without
    ``train.checkpoint_steps`` none, and the rows are not even digested. Rows are JSON (a vision
    row names its frames by content-addressed paths), so the digest is the same in any process."""
    if not config.checkpoint_steps:
        return Checkpoints(None, None)
    found = open_checkpoints(out, inputs_digest(rows, config, **inputs))
    return Checkpoints(found.folder, found.resume_from, config.checkpoint_steps)


def inputs_digest(rows: Sequence[Any], config: TrainConfig, **inputs: Any) -> str:
    """What a stage trains on, as one digest: rows, training config, base model, adapter."""
    settings = {k: v for k, v in config.model_dump(mode="json").items() if k not in _NOT_INPUTS}
    h = hashlib.sha256()
    h.update(json.dumps({"config": settings, **{k: str(v) for k, v in inputs.items()}},
                        sort_keys=True).encode())
    for row in rows:
        h.update(json.dumps(row, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def open_checkpoints(out: Path, digest: str) -> Checkpoints:
    """The checkpoints of the stage writing ``out`` with inputs ``digest``; those of other
    inputs are deleted."""
    folder = out.parent / f".{out.name}.checkpoints-{digest}"
    for other in out.parent.glob(f".{out.name}.checkpoints-*"):
        if other != folder:
            shutil.rmtree(other, ignore_errors=True)
    return Checkpoints(folder, _last_complete(folder))


def _last_complete(folder: Path) -> str | None:
    """The newest checkpoint the Trainer finished writing (its trainer_state.json is written
    last); a half-written one, from a kill during a save, is deleted."""
    found: list[tuple[int, Path]] = []
    for path in folder.glob("checkpoint-*"):
        step = path.name.removeprefix("checkpoint-")
        if not (path.is_dir() and step.isdigit()):
            continue
        if (path / "trainer_state.json").exists():
            found.append((int(step), path))
        else:
            shutil.rmtree(path, ignore_errors=True)
    return str(max(found)[1]) if found else None
