"""One evaluation episode as written to <out>/episodes/<task>.json."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Episode:
    task: str
    task_type: str
    won: bool
    steps: int
    progress: float
    actions: list[str] = field(default_factory=list)
    observations: list[str] = field(default_factory=list)
    mapped: int = 0  # free-form replies that had to be mapped to an admissible command
