"""Which tasks a stage draws from a split: a seeded sample, spread evenly over task types or not.

A split's own order groups games by type (ALFWorld's valid_train opens with Look-in-Light), so
"the first N" of it is one task type; ``stratified`` represents every type equally. Where the
evaluation draws its tasks in the split's own proportions, as WebShop's test goals are (81%
fashion in the first 200), an equal share per type trains on another distribution: ``uniform``
keeps the split's proportions.
"""

from __future__ import annotations

import random
from typing import Literal

from mctsep.core.types import Task

TaskSample = Literal["stratified", "uniform"]


def stratified(tasks: list[Task], n: int | None, seed: int | str) -> list[Task]:
    """``n`` tasks drawn round-robin over task types, each type shuffled by ``seed``."""
    if n is None or n >= len(tasks):
        return tasks
    rng = random.Random(str(seed))
    by_type: dict[str, list[Task]] = {}
    for task in tasks:
        by_type.setdefault(task.task_type, []).append(task)
    for group in by_type.values():
        rng.shuffle(group)
    chosen: list[Task] = []
    while len(chosen) < n:
        for group in by_type.values():
            if group and len(chosen) < n:
                chosen.append(group.pop())
    return chosen


def uniform(tasks: list[Task], n: int | None, seed: int | str) -> list[Task]:
    """``n`` tasks drawn uniformly without replacement by ``seed``: task types come in the
    split's proportions (in expectation)."""
    if n is None or n >= len(tasks):
        return tasks
    return random.Random(str(seed)).sample(tasks, n)


def draw(tasks: list[Task], n: int | None, seed: int | str, how: TaskSample) -> list[Task]:
    """``stratified`` or ``uniform`` by name (``loop.task_sample``)."""
    return uniform(tasks, n, seed) if how == "uniform" else stratified(tasks, n, seed)
