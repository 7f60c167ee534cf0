"""The contract between environments and everything above them.

Search, training and evaluation only ever see these types, so ALFWorld, generated scenes and
WebShop are interchangeable, and fake environments in unit tests are honest stand-ins.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

# The paper's outcome reward r_o (section 3.2): 1 completed, 0.5 partially completed, 0 otherwise.
PROGRESS_NONE = 0.0
PROGRESS_PARTIAL = 0.5
PROGRESS_DONE = 1.0


class EnvError(Exception):
    """A problem with the user's input (data path, split, game file): the message names the fix."""


@dataclass(frozen=True, slots=True)
class Task:
    """One episode's identity: enough to reset an environment to it and to name it in a report.

    ``id`` is stable across machines (a game path relative to ALFWORLD_DATA, or a generated
    task's seed name), so dataset rows written on one machine replay on another; ``source`` is
    where this machine loads it from.
    """

    id: str
    goal: str
    task_type: str
    source: str
    env: str = "alfworld"

    @property
    def slug(self) -> str:
        """A file name for per-task outputs: the id without ALFWorld's common prefix/suffix."""
        name = self.id.removeprefix("json_2.1.1/").removesuffix("/game.tw-pddl")
        return name.replace("/", "__")


@dataclass(frozen=True, slots=True)
class Step:
    observation: str
    reward: float
    done: bool
    won: bool
    progress: float


@dataclass(frozen=True, slots=True)
class Snapshot:
    """An exact earlier state of one environment instance.

    ``actions`` is the prefix from the reset, so any environment can restore by reset + replay;
    ``payload`` is an environment's own fast path (opaque to callers) and may be None.
    """

    task: Task
    actions: tuple[str, ...]
    payload: Any = field(default=None, compare=False, repr=False)


@runtime_checkable
class Env(Protocol):
    def reset(self, task: Task) -> str:
        """Start ``task``; return the first observation exactly as the environment prints it."""
        ...

    def step(self, action: str) -> Step: ...

    def actions(self) -> list[str]:
        """Admissible commands in the current state, in a deterministic order."""
        ...

    def snapshot(self) -> Snapshot: ...

    def restore(self, snapshot: Snapshot) -> None: ...

    def expert(self) -> list[str] | None:
        """An expert plan for the current task from its start, or None when there is none."""
        ...


class TaskSource(Protocol):
    """Lists the tasks of a split in a fixed order (evaluations and ``--limit`` depend on it)."""

    def splits(self) -> list[str]: ...

    def tasks(self, split: str) -> list[Task]: ...
