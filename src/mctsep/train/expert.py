"""D_expert: expert walkthroughs replayed on the engine, so each step has its real observation
and the admissible actions the policy will be offered (paper, "Imitation Learning")."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from mctsep.core.state import State
from mctsep.envs.base import Env, Task
from mctsep.search.extract import Trajectory


@dataclass
class ExpertData:
    """The winning walkthroughs, and how many plans did not win (and their longest length)."""

    trajectories: list[Trajectory] = field(default_factory=list)
    not_won: int = 0
    longest_plan: int = 0


def expert_data(
    env: Env, tasks: Iterable[Task], exclude: Iterable[str] = ("help",)
) -> ExpertData:
    """Replay each task's expert plan; plans that do not win (an episode cap shorter than the
    plan, a broken plan) are counted, not kept."""
    data = ExpertData()
    for task in tasks:
        env.reset(task)
        plan = env.expert() or []
        data.longest_plan = max(data.longest_plan, len(plan))
        found = replayed_trajectory(env, task, plan, exclude, "expert")
        if found is None:
            data.not_won += 1
        else:
            data.trajectories.append(found)
    return data


def expert_trajectories(
    env: Env, tasks: Iterable[Task], exclude: Iterable[str] = ("help",)
) -> list[Trajectory]:
    """Replay each task's expert plan; tasks whose plan does not win are skipped."""
    return expert_data(env, tasks, exclude).trajectories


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
        listed = tuple(a for a in env.actions() if a not in excluded)
        # a free-text action (WebShop's search for a product's title) was offered by the page's
        # search bar, if not by the list
        offered.append(listed if action in listed else (*listed, action))
        step = env.step(action)
        state = state.child(action, step.observation)
        won = step.won
        if step.done:
            break
    return Trajectory(task, state, tuple(offered), source) if won else None
