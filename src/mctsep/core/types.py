"""The data every layer speaks: a task, one environment step, an exact snapshot, an observation.

They live in ``core`` (below ``envs``, ``policy`` and ``search``) because all of them pass these
values around and none of them should import another to get them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

# The paper's outcome reward r_o (section 3.2): 1 completed, 0.5 partially completed, 0 otherwise.
PROGRESS_NONE = 0.0
PROGRESS_PARTIAL = 0.5
PROGRESS_DONE = 1.0


@dataclass(frozen=True, slots=True)
class Task:
    """One episode's identity: enough to reset an environment to it and to name it in a report.

    ``id`` is stable across machines (ALFWorld: a game path relative to its data folder; a
    generated task: its seed name), so dataset rows written on one machine replay on another;
    ``source`` is where this machine loads it from; ``env`` names the registered environment
    whose engine plays it (``mctsep.envs.registry``, which also names per-task files: ``slug_of``).
    """

    id: str
    goal: str
    task_type: str
    source: str
    env: str


@dataclass(frozen=True, slots=True)
class Observation:
    """What an environment shows after a step: text, and for visual environments a frame.

    ``image`` is an RGB frame (a PIL image or an H x W x 3 uint8 array) or None; it is kept out
    of equality so states stay cheap to compare and hash.
    """

    text: str
    image: Any = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Step:
    observation: str
    reward: float
    done: bool
    won: bool
    progress: float
    image: Any = field(default=None, compare=False, repr=False)  # a visual env's frame, if any


@dataclass(frozen=True, slots=True)
class Snapshot:
    """An exact earlier state of one environment instance.

    ``actions`` is the prefix from the reset, so any environment can restore by reset + replay;
    ``payload`` is an environment's own fast path (opaque to callers) and may be None.
    """

    task: Task
    actions: tuple[str, ...]
    payload: Any = field(default=None, compare=False, repr=False)
