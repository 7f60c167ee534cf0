"""ALFWorld text tasks: the real games under a data folder, and embedded generated games.

Both play on the same engine (``engine.AlfworldEnv``), so they register as two environments
that share everything but their task source:

    tasks.py      task discovery (splits, goals, the paper's six task types)
    progress.py   the paper's partial-completion reward, read off the PDDL goal
    engine.py     the engine behind the Env protocol, with exact fast snapshots and the planner
    speedups.py   engine speed-ups (same observations, less work)
    unpack.py     the data archives -> a writable cache
    paper.py      the published rows the paper's Tables 1-2 compare against
    generated/    procedurally generated games in the real games' format (no data set needed)

Importing this package registers ``alfworld`` and ``generated``; it does not import textworld
(the engine loads it when first built).
"""

from __future__ import annotations

import os
from pathlib import Path

from mctsep.core.types import Task
from mctsep.envs.alfworld.engine import AlfworldEnv, load_game
from mctsep.envs.alfworld.paper import PAPER_ROWS, PAPER_SPLIT
from mctsep.envs.alfworld.progress import GoalSpec, parse_goal, progress_of, start_progress
from mctsep.envs.alfworld.tasks import (
    GAMES_DIR,
    GENERATED_PREFIX,
    KNOWN_SPLITS,
    PAPER_TASK_TYPES,
    TASK_TYPES,
    AlfworldTasks,
    data_root,
    goal_of,
    read_game_file,
    task_type_of,
)
from mctsep.envs.registry import EnvSpec, register

__all__ = [
    "GAMES_DIR",
    "GENERATED_PREFIX",
    "KNOWN_SPLITS",
    "PAPER_ROWS",
    "PAPER_SPLIT",
    "PAPER_TASK_TYPES",
    "TASK_TYPES",
    "AlfworldEnv",
    "AlfworldTasks",
    "GoalSpec",
    "data_root",
    "goal_of",
    "load_game",
    "parse_goal",
    "progress_of",
    "start_progress",
    "read_game_file",
    "task_type_of",
]


def slug(task: Task) -> str:
    """Per-task file names without ALFWorld's common prefix and suffix."""
    name = task.id.removeprefix(f"{GAMES_DIR}/").removesuffix("/game.tw-pddl")
    return name.replace("/", "__")


def resolve(task: Task, data_path: str | Path | None) -> Task:
    """A real game written on another machine: the same id under this machine's data folder."""
    if task.source.startswith(GENERATED_PREFIX):
        return task
    raw = data_path if data_path is not None else os.environ.get("ALFWORLD_DATA")
    if raw and (Path(raw).expanduser() / task.id).exists():
        local = str(Path(raw).expanduser() / task.id)
        return Task(task.id, task.goal, task.task_type, local, task.env)
    return task


def data_version(data_path: str | Path | None) -> str:
    """The archives an unpack came from (name and size), or 'unpacked by hand'."""
    import json

    from mctsep.envs.alfworld.unpack import MARKER

    marker = data_root(data_path) / MARKER
    try:
        archives = json.loads(marker.read_text())
    except (OSError, ValueError):
        return "unpacked by hand"
    return ", ".join(f"{name} ({info['size']} B)" for name, info in sorted(archives.items()))


def _start_progress(task: Task) -> float:
    return start_progress(load_game(task)["pddl_problem"])


def _generated_tasks(data_path: str | Path | None):
    from mctsep.envs.alfworld.generated import GeneratedTasks

    return GeneratedTasks()


# The paper's visual ALFWorld renders AI2-THOR scenes: the ai2thor package downloads its Unity
# simulator build on first use and needs a display (or Vulkan) to run it, none of which the
# offline machines this project runs on have; only the text engine (TextWorld) is here.
NO_VISUAL_MODE = ("ALFWorld's visual mode needs AI2-THOR, which downloads its simulator at run "
                  "time and cannot run here (offline, no display); use --env babyai --mode "
                  "visual for a visual agent")

_SHARED = dict(make=lambda max_steps: AlfworldEnv(max_steps=max_steps),
               task_types=PAPER_TASK_TYPES, slug=slug, resolve=resolve,
               published=PAPER_ROWS, published_split=PAPER_SPLIT, train_split="train",
               start_progress=_start_progress, missing_modes={"visual": NO_VISUAL_MODE})
register(EnvSpec(name="alfworld", tasks=AlfworldTasks, eval_split="valid_seen",
                 version=data_version, **_SHARED))
register(EnvSpec(name="generated", tasks=_generated_tasks, eval_split="test",
                 version=lambda _path: "generated games v1", **_SHARED))
