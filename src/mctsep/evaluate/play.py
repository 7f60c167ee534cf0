"""Single-attempt evaluation, reported the way the paper's Tables 1-2 report ALFWorld.

One greedy episode per task, capped at ``max_steps`` (50), in this process or on Ray workers
(``evaluate.workers``). Every episode is written to ``<out>/episodes/<task>.json`` as soon as it
ends, so an interrupted evaluation resumes where it stopped; ``eval.json`` and ``eval.md`` are
derived from those files.

The tables (``evaluate.tables``) have the environment's task types as columns.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from mctsep.core import failpoints
from mctsep.core.atomic import atomic_open, write_json
from mctsep.core.errors import ParallelError
from mctsep.core.files import DataError, read_json
from mctsep.core.state import State
from mctsep.envs.base import Env, Task
from mctsep.envs.registry import slug_of
from mctsep.evaluate.episode import Episode, Played
from mctsep.evaluate.tables import markdown_table, summarise
from mctsep.policy.base import Describer, GenerativePolicy, Policy, fresh_cache
from mctsep.search.candidates import free_text_form, with_proposals
from mctsep.search.frames import first_frame

if TYPE_CHECKING:
    from mctsep.collect.base import TaskFailure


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


def episode_path(out: Path, task: Task) -> Path:
    """Where ``evaluate`` writes ``task``'s episode (its presence marks the task played)."""
    return out / "episodes" / f"{slug_of(task)}.json"


class Players(Protocol):
    """Plays tasks somewhere else (``evaluate.workers.play_workers``: on Ray workers) and delivers
    each ``Played`` as it finishes; returns the tasks given up."""

    def run(self, tasks: list[Task],
            deliver: Callable[[Task, Played, int], None]) -> list[TaskFailure]: ...


def evaluate(
    tasks: list[Task],
    env: Env | None,
    policy: Policy | None,
    out: Path,
    max_steps: int = 50,
    decode: str = "score",
    on_episode: Callable[[Episode, bool], None] | None = None,
    meta: dict[str, Any] | None = None,
    columns: Sequence[str] | None = None,
    workers: Players | None = None,
) -> dict[str, Any]:
    """Play every task once (skipping those already played under ``out``); write the report.

    In this process with ``env`` and ``policy``, or on ``workers``, which hold their own (then
    ``env`` and ``policy`` may be None). Either way the prompt cache is emptied before each
    task, so an episode does not depend on which tasks were played before it, or where."""
    if workers is None and (env is None or policy is None):
        raise ValueError("evaluate needs env and policy, or workers that hold their own")
    episodes: dict[str, Episode] = {}
    todo = []
    for task in tasks:
        path = episode_path(out, task)
        if path.exists():
            episodes[task.id] = _played(path)
            if on_episode:
                on_episode(episodes[task.id], True)
        else:
            todo.append(task)
    dtypes: set[str | None] = set()

    def deliver(task: Task, played: Played, _attempts: int) -> None:
        write_json(episode_path(out, task), played.episode.to_json())
        failpoints.reached("eval.episode")
        episodes[task.id] = played.episode
        dtypes.add(played.dtype)
        if on_episode:
            on_episode(played.episode, False)

    if workers is None:
        assert env is not None and policy is not None
        dtype = getattr(policy, "dtype", None)  # 'auto' as it resolved on this machine
        dtypes.add(dtype)
        for task in todo:
            fresh_cache(policy)
            deliver(task, Played(play(env, policy, task, max_steps, decode=decode), dtype), 1)
    elif todo and (failures := workers.run(todo, deliver)):
        raise ParallelError(
            f"{len(failures)} of {len(todo)} episodes could not be played (first: "
            f"{failures[0].task}: {failures[0].reason}); the others are written under {out}, "
            "and resuming plays the missing ones again")
    # What actually ran, for every table drawn from this report (not the caller's defaults).
    known = sorted(d for d in dtypes if d is not None)
    ran = {"max_steps": max_steps, "attempts": 1, "decode": decode,
           "dtype": ",".join(known) if known else None}
    report = summarise([episodes[t.id] for t in tasks], {**(meta or {}), **ran}, columns)
    with atomic_open(out / "eval.md") as fh:
        fh.write(markdown_table(report))
    write_json(out / "eval.json", report, indent=1)  # last: the marker of a finished evaluation
    return report
