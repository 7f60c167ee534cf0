"""Single-attempt evaluation, reported the way the paper's Tables 1-2 report ALFWorld.

One greedy episode per task, capped at ``max_steps`` (50). Every episode is written to
``<out>/episodes/<task>.json`` as soon as it ends, so an interrupted evaluation resumes where it
stopped; ``eval.json`` and ``eval.md`` are derived from those files.

The tables (``evaluate.tables``) have the environment's task types as columns.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from mctsep.core import failpoints
from mctsep.core.atomic import atomic_open, write_json
from mctsep.core.files import DataError, read_json
from mctsep.core.state import State
from mctsep.envs.base import Env, Task
from mctsep.envs.registry import slug_of
from mctsep.evaluate.episode import Episode
from mctsep.evaluate.tables import markdown_table, summarise
from mctsep.policy.base import Describer, GenerativePolicy, Policy
from mctsep.search.candidates import free_text_form, with_proposals
from mctsep.search.frames import first_frame


def play(
    env: Env,
    policy: Policy,
    task: Task,
    max_steps: int = 50,
    exclude: Iterable[str] = ("help",),
    decode: str = "score",
) -> Episode:
    """One greedy attempt. ``decode="score"`` picks by candidate scoring (never invalid);
    ``"generate"`` lets the model write and maps its text to the nearest admissible command.

    States carry a visual environment's frames; a describing policy's note on each state goes
    with the action taken there (as in the search), and into the episode's ``notes``."""
    excluded = set(exclude)
    observation = env.reset(task)
    frame = first_frame(env)
    state = State(task.goal, observation, frames=() if frame is None else (frame,))
    describes = isinstance(policy, Describer)
    episode = Episode(task.id, task.task_type, False, 0, 0.0, notes=[] if describes else None)
    for _ in range(max_steps):
        candidates = [a for a in env.actions() if a not in excluded]
        form = free_text_form(env)
        if form is not None and isinstance(policy, GenerativePolicy):
            candidates = with_proposals(candidates, form, policy.propose(state))
        if decode == "generate":
            from mctsep.policy.matching import nearest_command

            match = nearest_command(policy.generate(state), candidates)  # type: ignore[attr-defined]
            action, episode.mapped = match.command, episode.mapped + int(match.mapped)
        else:
            action = policy.act(state, candidates)
        note = policy.describe(state) if describes else None  # type: ignore[attr-defined]
        step = env.step(action)
        episode.actions.append(action)
        episode.observations.append(step.observation)
        if episode.notes is not None and note is not None:
            episode.notes.append(note)
        episode.steps += 1
        episode.progress = step.progress
        state = state.child(action, step.observation, step.image, note)
        if step.done:
            episode.won = step.won
            break
    return episode


def _played(path: Path) -> Episode:
    fix = "delete it to play the task again"
    try:
        return Episode(**read_json(path, dict, fix))
    except TypeError as exc:
        raise DataError(f"{path} is not an episode mctsep wrote ({exc}): {fix}") from exc


def evaluate(
    tasks: list[Task],
    env: Env,
    policy: Policy,
    out: Path,
    max_steps: int = 50,
    decode: str = "score",
    on_episode: Callable[[Episode, bool], None] | None = None,
    meta: dict[str, Any] | None = None,
    columns: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Play every task once (skipping those already played under ``out``); write the report."""
    episodes = []
    for task in tasks:
        path = out / "episodes" / f"{slug_of(task)}.json"
        resumed = path.exists()
        if resumed:
            episode = _played(path)
        else:
            episode = play(env, policy, task, max_steps, decode=decode)
            write_json(path, episode.to_json())
            failpoints.reached("eval.episode")
        episodes.append(episode)
        if on_episode:
            on_episode(episode, resumed)
    # What actually ran, for every table drawn from this report (not the caller's defaults).
    ran = {"max_steps": max_steps, "attempts": 1, "decode": decode,
           "dtype": getattr(policy, "dtype", None)}  # 'auto' as it resolved on this machine
    report = summarise(episodes, {**(meta or {}), **ran}, columns)
    with atomic_open(out / "eval.md") as fh:
        fh.write(markdown_table(report))
    write_json(out / "eval.json", report, indent=1)  # last: the marker of a finished evaluation
    return report


