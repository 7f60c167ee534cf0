"""Replaying expert plans: the check that every task is solvable as the engine plays it."""

from __future__ import annotations

from dataclasses import dataclass

from mctsep.envs.base import Env, FreeText, Task


def admissible(env: Env, action: str) -> bool:
    """Listed by ``env.actions()``, or of the free-text form its page takes (WebShop's
    ``search[...]``)."""
    if action in env.actions():
        return True
    form = env.free_text() if isinstance(env, FreeText) else None
    if form is None:
        return False
    head, _, tail = form.partition("{}")
    return action.startswith(head) and action.endswith(tail) and len(action) > len(form) - 2


@dataclass(frozen=True, slots=True)
class ExpertResult:
    task: Task
    won: bool
    steps: int
    progress: tuple[float, ...]
    reason: str = ""

    @property
    def final(self) -> float:
        """The outcome reward of the last state reached (WebShop: the purchase's score)."""
        return self.progress[-1] if self.progress else 0.0


def replay_expert(env: Env, task: Task) -> ExpertResult:
    """Play ``env.expert()`` from the start of ``task``; won must come at the last step only."""
    env.reset(task)
    plan = env.expert()
    if not plan:
        return ExpertResult(task, False, 0, (), "no expert plan")
    trace: list[float] = []
    for i, action in enumerate(plan, 1):
        if not admissible(env, action):
            reason = f"step {i}: '{action}' not admissible"
            return ExpertResult(task, False, i - 1, tuple(trace), reason)
        step = env.step(action)
        trace.append(step.progress)
        if step.won:
            reason = "" if i == len(plan) else f"won early at step {i} of {len(plan)}"
            return ExpertResult(task, True, i, tuple(trace), reason)
        if step.done:
            reason = (f"episode ended at step {i}" if i < len(plan)
                      else f"ended without a win (outcome {step.progress:g})")
            return ExpertResult(task, False, i, tuple(trace), reason)
    return ExpertResult(task, False, len(plan), tuple(trace), "plan ended without a win")
