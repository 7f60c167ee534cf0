"""D_expert: expert walkthroughs replayed on the engine, so each step has its real observation
and the admissible actions the policy will be offered (paper, "Imitation Learning")."""

from __future__ import annotations

from collections.abc import Iterable

from mctsep.envs.base import Env, Task
from mctsep.search.extract import Trajectory
from mctsep.state import State


def expert_trajectories(
    env: Env, tasks: Iterable[Task], exclude: Iterable[str] = ("help",)
) -> list[Trajectory]:
    """Replay each task's expert plan; tasks whose plan does not win are skipped."""
    excluded = set(exclude)
    out = []
    for task in tasks:
        observation = env.reset(task)
        plan = env.expert() or []
        state = State(task.goal, observation)
        offered: list[tuple[str, ...]] = []
        won = False
        for action in plan:
            offered.append(tuple(a for a in env.actions() if a not in excluded))
            step = env.step(action)
            state = state.child(action, step.observation)
            won = step.won
            if step.done:
                break
        if won:
            out.append(Trajectory(task, state, tuple(offered), "expert"))
    return out
