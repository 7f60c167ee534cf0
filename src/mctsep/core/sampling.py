"""Which tasks a stage draws from a split: a seeded sample spread evenly over task types.

A split's own order groups games by type (ALFWorld's valid_train opens with Look-in-Light), so
"the first N" of it is one task type; a run and a search both want every type represented.
"""

from __future__ import annotations

import random

from mctsep.core.types import Task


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
