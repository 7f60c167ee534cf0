"""A training stage's optimizer steps on the run's rich progress bars, with the latest loss.

Transformers' own tqdm bar is off (``disable_tqdm``): it would fight the run's rich display.
"""

from __future__ import annotations

from typing import Any

from transformers import TrainerCallback


class ProgressCallback(TrainerCallback):
    """Advances one bar of a rich ``Progress`` per optimizer step; shows the last logged loss."""

    def __init__(self, bars: Any, label: str) -> None:
        self.bars = bars
        self.label = label
        self.job: Any = None

    def on_train_begin(self, args, state, control, **kwargs):  # noqa: ANN001 (HF signature)
        self.job = self.bars.add_task(self.label, total=state.max_steps or None)

    def on_step_end(self, args, state, control, **kwargs):  # noqa: ANN001
        if self.job is not None:
            self.bars.update(self.job, completed=state.global_step)

    def on_log(self, args, state, control, logs=None, **kwargs):  # noqa: ANN001
        if self.job is not None and logs and "loss" in logs:
            self.bars.update(self.job, description=f"{self.label} (loss {logs['loss']:.3f})")
