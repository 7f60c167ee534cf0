"""Replaying expert plans: the check that every task is solvable as the engine plays it."""

from __future__ import annotations

from dataclasses import dataclass

from mctsep.envs.base import Env, Task


@dataclass(frozen=True, slots=True)
class ExpertResult:
    task: Task
    won: bool
    steps: int
    progress: tuple[float, ...]
    reason: str = ""


def replay_expert(env: Env, task: Task) -> ExpertResult:
    """Play ``env.expert()`` from the start of ``task``; won must come at the last step only."""
    env.reset(task)
    plan = env.expert()
    if not plan:
        return ExpertResult(task, False, 0, (), "no expert plan")
    trace: list[float] = []
    for i, action in enumerate(plan, 1):
        if action not in env.actions():
            reason = f"step {i}: '{action}' not admissible"
            return ExpertResult(task, False, i - 1, tuple(trace), reason)
        step = env.step(action)
        trace.append(step.progress)
        if step.won:
            reason = "" if i == len(plan) else f"won early at step {i} of {len(plan)}"
            return ExpertResult(task, True, i, tuple(trace), reason)
        if step.done:
            return ExpertResult(task, False, i, tuple(trace), f"episode ended at step {i}")
    return ExpertResult(task, False, len(plan), tuple(trace), "plan ended without a win")
