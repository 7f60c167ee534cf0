"""D_expert: expert walkthroughs replayed on the engine, so each step has its real observation
and the admissible actions the policy will be offered (paper, "Imitation Learning")."""

from __future__ import annotations

from collections.abc import Iterable

from mctsep.core.state import State
from mctsep.envs.base import Env, Task
from mctsep.search.extract import Trajectory


def expert_trajectories(
    env: Env, tasks: Iterable[Task], exclude: Iterable[str] = ("help",)
) -> list[Trajectory]:
    """Replay each task's expert plan; tasks whose plan does not win are skipped."""
    out = []
    for task in tasks:
        env.reset(task)
        found = replayed_trajectory(env, task, env.expert() or [], exclude, "expert")
        if found is not None:
            out.append(found)
    return out


def replayed_trajectory(
    env: Env,
    task: Task,
    actions: Iterable[str],
    exclude: Iterable[str] = ("help",),
    source: str = "expert",
) -> Trajectory | None:
    """``actions`` played from the task's start, with the observations and offered actions the
    engine gives (trajectories.jsonl keeps actions only); None when they do not win."""
    excluded = set(exclude)
    state = State(task.goal, env.reset(task))
    offered: list[tuple[str, ...]] = []
    won = False
    for action in actions:
        offered.append(tuple(a for a in env.actions() if a not in excluded))
        step = env.step(action)
        state = state.child(action, step.observation)
        won = step.won
        if step.done:
            break
    return Trajectory(task, state, tuple(offered), source) if won else None
