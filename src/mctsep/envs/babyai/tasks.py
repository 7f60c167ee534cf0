"""BabyAI tasks: (level, seed) pairs in fixed, disjoint seed ranges per split.

A BabyAI episode is fully determined by its level and the seed of ``env.reset(seed=...)``, so a
task is exactly that pair. Each split takes a fixed range of seeds, the same for every level:

    train  seeds 0 .. 199                        200 per level, 1000 tasks
    valid  seeds 1_000_000_000 .. +19            20 per level, 100 tasks (for tuning)
    test   seeds 2_000_000_000 .. +49            50 per level, 250 tasks

The ranges are far apart so no split can ever reach into another; valid starts where BabyAI's
own training scripts draw their validation episodes (``--val-seed``, default 1e9). Within a
split tasks go seed by seed, each seed through the levels easiest first, so the first N tasks
(``--limit N``) cover every level rather than only the easiest.

The goal is the mission minigrid generates for that seed (``env.mission``); listing a split
therefore resets each task once (1-10 ms each) and keeps the list for the process. The engine
checks the mission again on reset, so a task written under another minigrid version, which may
lay out the same seed differently, is an error rather than a silently different episode.

A task is ``Task(id="babyai:<gym id>/<seed>", goal=<mission>, task_type=<level name>,
source=<gym id>, env="babyai")``, in either observation mode (``env.mode``).
"""

from __future__ import annotations

import functools
import re

from mctsep.core.errors import EnvError
from mctsep.core.types import Task
from mctsep.envs.babyai.levels import BY_GYM_ID, LEVELS, Level, make_level, reset_level

ENV_NAME = "babyai"
SPLITS: dict[str, range] = {
    "train": range(0, 200),
    "valid": range(1_000_000_000, 1_000_000_020),
    "test": range(2_000_000_000, 2_000_000_050),
}
_TASK_ID = re.compile(r"^babyai:(BabyAI-[A-Za-z0-9]+-v\d+)/(\d+)$")


def task_id(level: Level, seed: int) -> str:
    return f"{ENV_NAME}:{level.gym_id}/{seed}"


def parse_task_id(tid: str) -> tuple[Level, int]:
    """``babyai:<gym id>/<seed>`` -> (level, seed); EnvError for anything else."""
    match = _TASK_ID.match(tid)
    if not match or match.group(1) not in BY_GYM_ID:
        known = ", ".join(level.gym_id for level in LEVELS)
        raise EnvError(f"'{tid}' is not a BabyAI task id: expected babyai:<level>/<seed> with a "
                       f"level among {known} (list tasks with BabyAITasks)")
    return BY_GYM_ID[match.group(1)], int(match.group(2))


def split_of(seed: int) -> str | None:
    """The split whose seed range holds ``seed``, or None (a seed no split lists)."""
    return next((name for name, seeds in SPLITS.items() if seed in seeds), None)


@functools.lru_cache(maxsize=4096)
def mission(gym_id: str, seed: int) -> str:
    """The mission minigrid generates for ``seed`` on level ``gym_id`` (one reset)."""
    return _missions(gym_id, (seed,))[0]


def _missions(gym_id: str, seeds: tuple[int, ...]) -> list[str]:
    env = make_level(gym_id)
    out = []
    for seed in seeds:
        reset_level(env, seed)
        out.append(str(env.mission))
    return out


def slug(task: Task) -> str:
    """``babyai:BabyAI-GoToLocal-v0/17`` -> ``GoToLocal-17`` (file names without ':' or '/')."""
    try:
        level, seed = parse_task_id(task.id)
    except EnvError:
        return task.id.replace("/", "__").replace(":", "_")
    return f"{level.name}-{seed}"


class BabyAITasks:
    """The BabyAI tasks as mctsep tasks (``envs.base.TaskSource``): splits train, valid, test.

    ``env`` is the registered name the tasks carry (``babyai``); the observation mode is the
    config's (``env.mode``), so a task is the same task in text and with frames.
    """

    def __init__(self, env: str = ENV_NAME, levels: tuple[Level, ...] = LEVELS) -> None:
        self.env = env
        self.levels = levels

    def splits(self) -> list[str]:
        return list(SPLITS)

    def tasks(self, split: str) -> list[Task]:
        if split not in SPLITS:
            raise EnvError(f"no BabyAI split '{split}': choose one of {', '.join(SPLITS)}")
        goals = {level.gym_id: _split_missions(level.gym_id, split) for level in self.levels}
        return [self.task(level, seed, goals[level.gym_id][i])
                for i, seed in enumerate(SPLITS[split]) for level in self.levels]

    def task(self, level: Level, seed: int, goal: str | None = None) -> Task:
        return Task(id=task_id(level, seed),
                    goal=goal if goal is not None else mission(level.gym_id, seed),
                    task_type=level.name, source=level.gym_id, env=self.env)

    def split_sizes(self) -> dict[str, int]:
        return {name: len(seeds) * len(self.levels) for name, seeds in SPLITS.items()}


@functools.lru_cache(maxsize=64)
def _split_missions(gym_id: str, split: str) -> tuple[str, ...]:
    return tuple(_missions(gym_id, tuple(SPLITS[split])))
