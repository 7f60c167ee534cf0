"""Shared pieces of the BabyAI tests: the test tasks, and the engine's full state as plain data."""

from __future__ import annotations

import functools
from typing import Any

from mctsep.core.types import Task
from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.envs.babyai.tasks import BabyAITasks


@functools.cache
def eval_tasks() -> tuple[Task, ...]:
    return tuple(BabyAITasks().tasks("test"))


def of_level(name: str, n: int = 1) -> list[Task]:
    """The first ``n`` test tasks of level ``name`` (e.g. ``"PutNextLocal"``)."""
    return [t for t in eval_tasks() if t.task_type == name][:n]


def world(env: BabyAIEnv) -> tuple[Any, ...]:
    """Everything an episode's future depends on, comparable with ==: the grid, the agent,
    what it carries, both step counts, the verifier's memory and the engine's counters."""
    m = env.minigrid
    carrying = None if m.carrying is None else m.carrying.encode()
    verifier = getattr(m.instrs, "preCarrying", None)
    return (m.grid.encode().tobytes(), tuple(int(v) for v in m.agent_pos), int(m.agent_dir),
            carrying, int(m.step_count), None if verifier is None else verifier.encode(),
            env.steps, env.done, env.won, env.observation().text)
