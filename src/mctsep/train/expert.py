"""D_expert: expert walkthroughs replayed on the engine, so each step has its real observation
and the admissible actions the policy will be offered (paper, "Imitation Learning").

On a visual environment the states carry the frames the engine showed, and each action a note:
what the expert "saw" in the state it acted in. The expert (BabyAI's bot) writes no text, so the
note is the environment's own description of that observation (``envs.base.TextView``; BabyAI:
BabyAI-Text's lines, what the text mode shows). A vision-language policy's reply is
``{"what_you_see": note, "action": a}``, and its later prompts show the notes in place of the
frames (the selective representation): SFT on these rows teaches it to write what_you_see as a
faithful account of the frame, the text the search then keeps in its prompts, before any
search has run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from mctsep.core.state import State
from mctsep.envs.base import Env, Task, TextView
from mctsep.search.extract import Trajectory
from mctsep.search.frames import first_frame

# How a description's lines become one note: sentences, no final period (a note that ends with
# a letter tokenises the same alone and inside its reply: policy.multimodal)
NOTE_JOIN = ". "


@dataclass
class ExpertData:
    """The winning walkthroughs, and how many plans did not win (and their longest length)."""

    trajectories: list[Trajectory] = field(default_factory=list)
    not_won: int = 0
    longest_plan: int = 0


def expert_data(
    env: Env, tasks: Iterable[Task], exclude: Iterable[str] = ("help",),
    on_task: Callable[[Task], None] | None = None,
) -> ExpertData:
    """Replay each task's expert plan; plans that do not win (an episode cap shorter than the
    plan, a broken plan) are counted, not kept. ``on_task`` is called after each task (progress:
    1,000 ALFWorld walkthroughs take over half an hour on a 2-core CPU)."""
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
        if on_task is not None:
            on_task(task)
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
    observation = env.reset(task)
    frame = first_frame(env)
    state = State(task.goal, observation, frames=() if frame is None else (frame,))
    offered: list[tuple[str, ...]] = []
    won = False
    for action in actions:
        listed = tuple(a for a in env.actions() if a not in excluded)
        # a free-text action (WebShop's search for a product's title) was offered by the page's
        # search bar, if not by the list
        offered.append(listed if action in listed else (*listed, action))
        note = seen_note(env) if state.frames else None
        step = env.step(action)
        state = state.child(action, step.observation, step.image, note)
        won = step.won
        if step.done:
            break
    return Trajectory(task, state, tuple(offered), source) if won else None


def seen_note(env: Env) -> str | None:
    """What the expert saw in the current state, as the environment words it (module
    docstring); None where it cannot."""
    if not isinstance(env, TextView):
        return None
    return NOTE_JOIN.join(line.strip().rstrip(".") for line in env.description())
