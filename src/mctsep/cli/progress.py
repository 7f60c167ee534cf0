"""One progress-bar style for every long command, and progress lines where there is no terminal.

Rich draws a live bar only on a terminal: with output to a log file (a long run under nohup) it
prints nothing until the bar finishes, so an hour of training looks like a hang. There the same
bars print one plain line per task at most every ``LINE_INTERVAL_S`` seconds, and when it ends.
A resumed stage first counts the tasks it had finished, all within its first instant: those steps
print no line (``SETTLE_S``), so the first line says how far the resumed stage stands ("57/150"),
not "1/150".
"""

from __future__ import annotations

import time
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

LINE_INTERVAL_S = 60.0
SETTLE_S = 1.0  # steps this soon after a task starts are a resumed stage's recount: no line


class LinedProgress(Progress):
    """A rich ``Progress`` that, off a terminal, also prints each task's state as a line."""

    def __init__(self, *columns: Any, interval: float = LINE_INTERVAL_S, settle: float = SETTLE_S,
                 **kwargs: Any) -> None:
        super().__init__(*columns, **kwargs)
        self.interval = interval
        self.settle = settle
        self._said: dict[TaskID, float] = {}  # when each task last printed a line
        self._ended: set[TaskID] = set()

    def update(self, task_id: TaskID, **kwargs: Any) -> None:
        super().update(task_id, **kwargs)
        self._line(task_id)

    def advance(self, task_id: TaskID, advance: float = 1) -> None:
        super().advance(task_id, advance)
        self._line(task_id)

    def _line(self, task_id: TaskID) -> None:
        if self.console.is_terminal or task_id in self._ended:
            return
        task = next(t for t in self.tasks if t.id == task_id)
        now = time.monotonic()
        if not task.finished and (now - self._said.get(task_id, -float("inf")) < self.interval
                                  or (task.elapsed or 0.0) < self.settle):
            return
        self._said[task_id] = now
        if task.finished:
            self._ended.add(task_id)
        self.console.print(progress_line(task.description, task.completed, task.total,
                                         task.elapsed, task.time_remaining), highlight=False)


def progress_line(label: str, done: float, total: float | None, elapsed: float | None,
                  remaining: float | None) -> str:
    """'eval base model: 12/200, 4:03 elapsed, ~1:02:10 left' (no estimate before one step)."""
    count = f"{done:g}/{total:g}" if total else f"{done:g}"
    line = f"{label}: {count}, {_clock(elapsed or 0.0)} elapsed"
    return line + (f", ~{_clock(remaining)} left" if remaining is not None and done else "")


def _clock(seconds: float) -> str:
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


def task_progress(console: Console) -> Progress:
    return LinedProgress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
    )
