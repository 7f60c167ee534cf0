"""An embedded, offline task source: procedurally generated ALFWorld games.

The main job must run with no data set, so mctsep writes ALFWorld games itself: PDDL problems
over the domain and grammar the alfworld package ships, for all six task types, each solvable
with an expert plan, and each a dict in the exact ``game.tw-pddl`` format of the real games,
so the same adapter and the same TextWorld engine play both. A seed fixes a game byte for byte
(``random.Random(seed)`` is the only source of chance). Scenes are smaller than ALFRED's (6-12
receptacles instead of 14-33) so they load fast, but are stocked from the real games' statistics:
room kinds, receptacle mixes, where each object usually sits, closed doors, distractors.

    game = game_data(7)                      # {"pddl_domain", "grammar", "pddl_problem", ...}
    tasks = GeneratedTasks().tasks("train", n=12)
"""

from __future__ import annotations

import random
from functools import lru_cache
from typing import Any

from mctsep.envs.alfworld.generated import render
from mctsep.envs.alfworld.generated.catalog import PAPER_NAMES, TASK_TYPES
from mctsep.envs.alfworld.generated.scene import Spec, build_scene, draw_spec
from mctsep.envs.base import EnvError, Task

__all__ = [
    "PAPER_NAMES",
    "SPLITS",
    "TASK_TYPES",
    "GeneratedTasks",
    "game_data",
    "goal_for_seed",
    "seed_of",
    "spec_for_seed",
    "task_for_seed",
    "task_type_for_seed",
]

# Disjoint seed ranges per split: a test game is never a training game.
SPLITS: dict[str, range] = {
    "train": range(0, 10_000),
    "test": range(1_000_000, 1_000_000 + 1_200),
}
SOURCE_PREFIX = "generated:"


def task_type_for_seed(seed: int) -> str:
    """Seeds cycle through the six types, so any 6k consecutive seeds are balanced."""
    return TASK_TYPES[seed % len(TASK_TYPES)]


def spec_for_seed(seed: int) -> Spec:
    """The task a seed stands for (type, room kind, object, receptacle, wording) without
    building its scene: listing 10,000 tasks must not cost 10,000 scenes."""
    task_type = task_type_for_seed(seed)
    n_templates = len(render.goal_library()[task_type]["templates"])
    return draw_spec(random.Random(seed), seed, task_type, n_templates)


@lru_cache(maxsize=512)
def _game(seed: int) -> tuple[tuple[str, Any], ...]:
    rng = random.Random(seed)
    task_type = task_type_for_seed(seed)
    n_templates = len(render.goal_library()[task_type]["templates"])
    spec = draw_spec(rng, seed, task_type, n_templates)
    scene = build_scene(spec, rng)
    return (
        ("pddl_domain", render.domain_text()),
        ("grammar", render.grammar_with_task(spec)),
        ("pddl_problem", render.problem_text(scene)),
        ("solvable", True),
        ("walkthrough", tuple(render.walkthrough(scene))),
    )


def game_data(seed: int) -> dict[str, Any]:
    """The ``game.tw-pddl`` dict for a seed (a fresh copy; the cache keeps an immutable one)."""
    if not isinstance(seed, int) or seed < 0:
        raise EnvError(f"a generated game's seed is a non-negative integer, not {seed!r}")
    data = dict(_game(seed))
    data["walkthrough"] = list(data["walkthrough"])
    return data


def goal_for_seed(seed: int) -> str:
    """The task description the game's first observation ends with (without "Your task is to:")."""
    return render.goal_text(spec_for_seed(seed))


def task_for_seed(seed: int, split: str) -> Task:
    spec = spec_for_seed(seed)
    return Task(
        id=f"generated/{split}/{seed}",
        goal=render.goal_text(spec),
        task_type=PAPER_NAMES[spec.task_type],
        source=f"{SOURCE_PREFIX}{seed}",
        env="alfworld",
    )


def seed_of(source: str) -> int | None:
    """The seed in a generated task's ``source`` (``"generated:42"`` -> 42), else None."""
    if not source.startswith(SOURCE_PREFIX):
        return None
    tail = source[len(SOURCE_PREFIX):]
    if not tail.isdigit():
        raise EnvError(f"malformed generated task source {source!r} (expected generated:<seed>)")
    return int(tail)


class GeneratedTasks:
    """The generated games as a TaskSource: ``train`` and ``test``, in seed order."""

    def splits(self) -> list[str]:
        return list(SPLITS)

    def tasks(self, split: str, n: int | None = None) -> list[Task]:
        if split not in SPLITS:
            raise EnvError(f"no generated split {split!r} (available: {', '.join(SPLITS)})")
        seeds = SPLITS[split]
        if n is not None:
            if n < 0:
                raise EnvError(f"the number of tasks must be non-negative, not {n}")
            seeds = seeds[:n]
        return [task_for_seed(seed, split) for seed in seeds]
