"""One evaluation episode as written to <out>/episodes/<task>.json."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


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
    # a describing policy's "what_you_see" with each action (None: a text policy wrote none)
    notes: list[str] | None = None

    def to_json(self) -> dict[str, Any]:
        """The episode file's content; ``notes`` only where written, so a text policy's
        episodes are what they were."""
        data = asdict(self)
        if self.notes is None:
            data.pop("notes")
        return data


@dataclass(frozen=True)
class Played:
    """An episode as a player delivers it, with the dtype its policy resolved to (``auto``
    depends on the machine that played it)."""

    episode: Episode
    dtype: str | None
