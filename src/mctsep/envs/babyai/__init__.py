"""BabyAI (Chevalier-Boisvert et al., 2019) from the ``minigrid`` package, in text or with frames.

    levels.py     the five levels (GoToRedBallGrey ... Open) and building one from minigrid
    tasks.py      tasks = (level, seed), fixed disjoint seed ranges for train / valid / test
    actions.py    BALROG's six text actions and which of them do something in a state
    describe.py   BabyAI-Text's description of the egocentric view (BALROG's text mode)
    engine.py     the Env: text or visual observations, outcome reward, exact snapshots
    expert.py     minigrid's BabyAI bot as the expert plan
    prompt.py     the policy's system turns (text, visual)

Importing this package registers two environments on the same tasks and engine: ``babyai``
(text observations) and ``babyai_visual`` (a short text and the RGB frame of the agent's view
in ``Step.image``). They are two names rather than a config field because the registry's
``make(max_steps)`` is the one way the layers above build an engine, and ``env.name`` is the
config value that already picks one. minigrid is imported when an engine or a task list is
first built. docs/babyai.md has the levels, split sizes, modes and the expert's score.
"""

from __future__ import annotations

from pathlib import Path

from mctsep.core.types import Task
from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.envs.babyai.levels import LEVELS, TASK_TYPES, minigrid_version
from mctsep.envs.babyai.prompt import SYSTEM_PROMPT, VISUAL_SYSTEM_PROMPT
from mctsep.envs.babyai.tasks import SPLITS, BabyAITasks, slug
from mctsep.envs.registry import EnvSpec, register

__all__ = ["LEVELS", "SPLITS", "TASK_TYPES", "BabyAIEnv", "BabyAITasks"]

TASKS_VERSION = "babyai tasks v1"
VISUAL_ENV = "babyai_visual"


def data_version(data_path: str | Path | None) -> str:
    """minigrid's version and the task list's: a seed's layout is minigrid's to draw."""
    levels = ", ".join(level.name for level in LEVELS)
    seeds = "; ".join(f"{name} {r.start}-{r.stop - 1}" for name, r in SPLITS.items())
    return f"minigrid {minigrid_version()}; {TASKS_VERSION}: {levels}; seeds {seeds}"


def _start_progress(task: Task) -> float:
    return 0.0  # minigrid's verifier judges a mission only after an action


_SHARED = dict(task_types=TASK_TYPES, train_split="train", eval_split="test", slug=slug,
               version=data_version, start_progress=_start_progress, metric="success")
register(EnvSpec(name="babyai", tasks=lambda data_path: BabyAITasks("babyai"),
                 make=lambda max_steps: BabyAIEnv(max_steps=max_steps, mode="text"),
                 system_prompt=SYSTEM_PROMPT, **_SHARED))
register(EnvSpec(name=VISUAL_ENV, tasks=lambda data_path: BabyAITasks(VISUAL_ENV),
                 make=lambda max_steps: BabyAIEnv(max_steps=max_steps, mode="visual"),
                 system_prompt=VISUAL_SYSTEM_PROMPT, **_SHARED))
