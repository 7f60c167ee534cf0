"""BabyAI (Chevalier-Boisvert et al., 2019) from the ``minigrid`` package, in text or with frames.

    levels.py     the five levels (GoToRedBallGrey ... Open) and building one from minigrid
    tasks.py      tasks = (level, seed), fixed disjoint seed ranges for train / valid / test
    actions.py    BALROG's six text actions and which of them do something in a state
    describe.py   BabyAI-Text's description of the egocentric view (BALROG's text mode)
    engine.py     the Env: text or visual observations, outcome reward, exact snapshots
    expert.py     minigrid's BabyAI bot as the expert plan
    prompt.py     the policy's system turns (text, visual; the action alone or the JSON reply)

Importing this package registers ``babyai`` with two observation modes (``env.mode``):
``text`` (the default: BabyAI-Text's description of the view) and ``visual`` (a short text and
the RGB frame of the agent's view in ``Step.image``); the registry builds the engine in the
configured mode (``EnvSpec.engine``). Tasks are the same in both modes (``Task.env`` is
``babyai``), so results compare task by task. minigrid is imported when an engine or a task
list is first built. docs/babyai.md has the levels, split sizes, modes and the expert's score.
"""

from __future__ import annotations

from pathlib import Path

from mctsep.core.types import Task
from mctsep.envs.babyai.engine import MODES, BabyAIEnv
from mctsep.envs.babyai.levels import LEVELS, TASK_TYPES, minigrid_version
from mctsep.envs.babyai.prompt import (
    JSON_SYSTEM_PROMPT,
    SYSTEM_PROMPT,
    VISUAL_JSON_SYSTEM_PROMPT,
    VISUAL_SYSTEM_PROMPT,
)
from mctsep.envs.babyai.tasks import SPLITS, BabyAITasks, slug
from mctsep.envs.registry import EnvSpec, register

__all__ = ["LEVELS", "SPLITS", "TASK_TYPES", "BabyAIEnv", "BabyAITasks"]

TASKS_VERSION = "babyai tasks v1"


def data_version(data_path: str | Path | None) -> str:
    """minigrid's version and the task list's: a seed's layout is minigrid's to draw."""
    levels = ", ".join(level.name for level in LEVELS)
    seeds = "; ".join(f"{name} {r.start}-{r.stop - 1}" for name, r in SPLITS.items())
    return f"minigrid {minigrid_version()}; {TASKS_VERSION}: {levels}; seeds {seeds}"


def _start_progress(task: Task) -> float:
    return 0.0  # minigrid's verifier judges a mission only after an action


register(EnvSpec(
    name="babyai", tasks=lambda data_path: BabyAITasks(),
    make=lambda max_steps, mode: BabyAIEnv(max_steps=max_steps, mode=mode),
    task_types=TASK_TYPES, train_split="train", eval_split="test", slug=slug,
    version=data_version, start_progress=_start_progress, metric="success",
    modes=MODES, system_prompt=SYSTEM_PROMPT, mode_prompts={"visual": VISUAL_SYSTEM_PROMPT},
    json_prompts={"text": JSON_SYSTEM_PROMPT, "visual": VISUAL_JSON_SYSTEM_PROMPT},
))
