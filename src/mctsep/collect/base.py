"""The collection's vocabulary: what a finished search yields, a given-up task, a Searcher.

Kept apart from the writer and from the searchers so that each searcher (in this process, on
Ray workers) imports only this, and nothing imports back up.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from mctsep.core.types import Task
from mctsep.search.tree import Tree


@dataclass(frozen=True, slots=True)
class TaskYield:
    task: str
    task_type: str
    won: bool  # the episode the search played ended in a win
    success_found: bool  # some success anywhere in the tree (B not empty under b_rule "all")
    trajectories: int  # this tree's share of B, under search.b_rule
    pairs: int
    env_steps: int
    policy_calls: int
    seconds: float
    nodes: int
    resumed: bool
    attempts: int = 1  # searches started for this task (2: its first worker crashed or timed out)


@dataclass(frozen=True, slots=True)
class TaskFailure:
    """A task given up after its retry; it has no tree, so a resumed collection tries it again."""

    task: str
    reason: str
    attempts: int


# Called once per finished search: the task, its tree, and how many attempts it took.
Deliver = Callable[[Task, Tree, int], None]


class Searcher(Protocol):
    """Runs the searches of a collection: in this process, or spread over workers."""

    def run(self, tasks: list[Task], deliver: Deliver) -> list[TaskFailure]: ...
