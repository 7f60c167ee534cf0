"""The contract between environments and everything above them.

Search, training and evaluation only ever see these types, so ALFWorld, generated scenes and
WebShop are interchangeable, and fake environments in unit tests are honest stand-ins. An
environment package imports what it implements from here (the data types live in ``core``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from mctsep.core.errors import EnvError
from mctsep.core.types import (
    PROGRESS_DONE,
    PROGRESS_NONE,
    PROGRESS_PARTIAL,
    Observation,
    Snapshot,
    Step,
    Task,
)

__all__ = [
    "PROGRESS_DONE",
    "PROGRESS_NONE",
    "PROGRESS_PARTIAL",
    "Env",
    "EnvError",
    "FreeText",
    "IdleActions",
    "Observation",
    "Oracle",
    "Snapshot",
    "Step",
    "Task",
    "TaskSource",
    "TextView",
]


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


@runtime_checkable
class FreeText(Protocol):
    """An environment some of whose pages take free text (WebShop's search bar).

    ``actions()`` there lists what the environment itself offers (WebShop: the instruction as
    the query); any action of the form ``free_text()`` returns (a template with one ``{}``) is
    admissible too, and the search adds the policy's own (``search.candidates``).
    """

    def free_text(self) -> str | None:
        """The free-text action form the current page accepts (``"search[{}]"``), or None."""
        ...


@runtime_checkable
class IdleActions(Protocol):
    """An environment that can tell which admissible actions would change nothing but the step
    count (WebShop: clicking an option value that is already selected).

    Such a click is a self-loop of the search: its child is its parent's state one step later,
    and a greedy rollout that copies its last click spends the whole horizon on it. WebShop's
    text mode does not show which options are selected, so the model cannot see the loop; the
    engine can (``search.skip_idle``).
    """

    def idle_actions(self) -> list[str]:
        """The admissible actions (a subset of ``actions()``) that leave the state unchanged."""
        ...


@runtime_checkable
class TextView(Protocol):
    """An environment that can put its current observation in words even where it shows a
    frame (BabyAI: BabyAI-Text's description of the view, in either mode).

    Expert trajectories on a visual environment take it as what the expert "saw" at each step
    (``train.expert``): the note a vision-language policy learns to write with its action.
    """

    def description(self) -> list[str]:
        """The current observation as lines of text, as the environment's text mode shows it."""
        ...


class TaskSource(Protocol):
    """Lists the tasks of a split in a fixed order (evaluations and ``--limit`` depend on it)."""

    def splits(self) -> list[str]: ...

    def tasks(self, split: str) -> list[Task]: ...


@runtime_checkable
class Oracle(Protocol):
    """An environment's own judge of a state, where it has one (ALFWorld: its PDDL planner).

    Used by ``mctsep.analysis`` to audit MCTS's preference labels; search never needs it.
    """

    def steps_to_goal(self) -> int | None:
        """Length of the shortest known plan from the current state to the goal (0 once won);
        None when the goal can no longer be reached."""
        ...
