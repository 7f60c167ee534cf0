"""Single-attempt evaluation, reported the way the paper's Tables 1-2 report ALFWorld.

One greedy episode per task, capped at ``max_steps`` (50). Every episode is written to
``<out>/episodes/<task>.json`` as soon as it ends, so an interrupted evaluation resumes where it
stopped; ``eval.json`` and ``eval.md`` are derived from those files.

Steps are reported two ways because the paper does not say which it uses: the mean over all
tasks (a failure counts the steps it took, i.e. the cap) and the mean over successes only.
Success rates carry Wilson 95% intervals: a split of 140 games has 13 to 35 per type.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mctsep.atomic import atomic_open, write_json
from mctsep.envs.alfworld import PAPER_TASK_TYPES
from mctsep.envs.base import Env, Task
from mctsep.policy.base import Policy
from mctsep.state import State


@dataclass
class Episode:
    task: str
    task_type: str
    won: bool
    steps: int
    progress: float
    actions: list[str] = field(default_factory=list)
    observations: list[str] = field(default_factory=list)
    mapped: int = 0  # free-form replies that had to be mapped to an admissible command


def play(
    env: Env,
    policy: Policy,
    task: Task,
    max_steps: int = 50,
    exclude: Iterable[str] = ("help",),
    decode: str = "score",
) -> Episode:
    """One greedy attempt. ``decode="score"`` picks by candidate scoring (never invalid);
    ``"generate"`` lets the model write and maps its text to the nearest admissible command."""
    excluded = set(exclude)
    observation = env.reset(task)
    state = State(task.goal, observation)
    episode = Episode(task.id, task.task_type, False, 0, 0.0)
    for _ in range(max_steps):
        candidates = [a for a in env.actions() if a not in excluded]
        if decode == "generate":
            from mctsep.policy.matching import nearest_command

            match = nearest_command(policy.generate(state), candidates)  # type: ignore[attr-defined]
            action, episode.mapped = match.command, episode.mapped + int(match.mapped)
        else:
            action = policy.act(state, candidates)
        step = env.step(action)
        episode.actions.append(action)
        episode.observations.append(step.observation)
        episode.steps += 1
        episode.progress = step.progress
        state = state.child(action, step.observation)
        if step.done:
            episode.won = step.won
            break
    return episode


def evaluate(
    tasks: list[Task],
    env: Env,
    policy: Policy,
    out: Path,
    max_steps: int = 50,
    decode: str = "score",
    on_episode: Callable[[Episode, bool], None] | None = None,
    meta: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Play every task once (skipping those already played under ``out``); write the report."""
    episodes = []
    for task in tasks:
        path = out / "episodes" / f"{task.slug}.json"
        resumed = path.exists()
        if resumed:
            episode = Episode(**json.loads(path.read_text()))
        else:
            episode = play(env, policy, task, max_steps, decode=decode)
            write_json(path, asdict(episode))
        episodes.append(episode)
        if on_episode:
            on_episode(episode, resumed)
    report = summarise(episodes, meta or {})
    write_json(out / "eval.json", report, indent=1)
    with atomic_open(out / "eval.md") as fh:
        fh.write(markdown_table(report))
    return report


# --- statistics ---------------------------------------------------------------------------------


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% by default)."""
    if n == 0:
        return (0.0, 0.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _group(episodes: list[Episode]) -> dict[str, Any]:
    n = len(episodes)
    wins = [e for e in episodes if e.won]
    lo, hi = wilson(len(wins), n)
    return {
        "tasks": n,
        "successes": len(wins),
        "success_rate": len(wins) / n if n else 0.0,
        "success_ci95": [lo, hi],
        "steps_all": sum(e.steps for e in episodes) / n if n else 0.0,
        "steps_successes": sum(e.steps for e in wins) / len(wins) if wins else None,
        "mean_progress": sum(e.progress for e in episodes) / n if n else 0.0,
        "mapped_actions": sum(e.mapped for e in episodes),
    }


def summarise(episodes: list[Episode], meta: dict[str, Any]) -> dict[str, Any]:
    by_type = {
        name: _group([e for e in episodes if e.task_type == name])
        for name in PAPER_TASK_TYPES
        if any(e.task_type == name for e in episodes)
    }
    return {"meta": meta, "overall": _group(episodes), "by_type": by_type}


# --- tables -----------------------------------------------------------------------------------

# The paper's text-only rows (Tables 1-2). Its ALFWorld test split is the unseen one (134 games);
# Reflexion's numbers come from repeated attempts, every other row from a single attempt.
PAPER_SPLIT = "valid_unseen (134 games, as in the paper's code)"
PAPER_ROWS: list[dict[str, Any]] = [
    {"method": "BUTLER", "model": "BUTLER (seq2seq)", "attempts": "1",
     "success": [0.26, 0.31, 0.41, 0.69, 0.27, 0.12, 0.29], "steps": None},
    {"method": "ReAct", "model": "GPT-3 (text-davinci-002)", "attempts": "1",
     "success": [0.54, 0.71, 0.65, 0.62, 0.44, 0.28, 0.35],
     "steps": [20.6, 18.1, 18.8, 18.2, 23.2, 23.7, 25.5]},
    {"method": "Reflexion", "model": "GPT-3", "attempts": "several (with reflection)",
     "success": [0.91, 0.96, 1.00, 0.81, 0.83, 0.94, 0.88],
     "steps": [18.7, 17.4, 17.0, 19.4, 21.6, 16.9, 21.6]},
    {"method": "MCTS-EP (paper)", "model": "Llama-3.1-8B-Instruct", "attempts": "1",
     "success": [0.92, 1.00, 1.00, 0.91, 0.80, 1.00, 0.67],
     "steps": [10.2, 11.5, 9.2, 12.3, 8.8, 8.7, 11.8]},
]


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown_table(report: dict[str, Any]) -> str:
    """Success rate and steps per task type, in the paper's column order, with 95% intervals."""
    cols = ["All", *PAPER_TASK_TYPES]
    groups = [report["overall"], *(report["by_type"].get(t) for t in PAPER_TASK_TYPES)]
    head = "| | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols) + "\n"

    def row(name: str, cell: Callable[[dict[str, Any]], str]) -> str:
        return f"| {name} | " + " | ".join(cell(g) if g else "-" for g in groups) + " |\n"

    meta = report.get("meta", {})
    title = ", ".join(f"{k} {v}" for k, v in meta.items() if v is not None)
    out = f"**Evaluation** ({title}; one attempt per task)\n\n" if title else ""
    out += head
    out += row("tasks", lambda g: str(g["tasks"]))
    out += row("success rate", lambda g: _fmt(g["success_rate"]))
    out += row("95% CI", lambda g: f"{g['success_ci95'][0]:.2f}-{g['success_ci95'][1]:.2f}")
    out += row("steps (all tasks)", lambda g: _fmt(g["steps_all"], 1))
    out += row("steps (successes)", lambda g: _fmt(g["steps_successes"], 1))
    return out


def comparison_table(report: dict[str, Any], label: str) -> str:
    """Our measured row next to the paper's rows, each with split, model and attempts."""
    cols = ["All", *PAPER_TASK_TYPES]
    meta = report.get("meta", {})
    out = "| method | model | split | attempts | metric | " + " | ".join(cols) + " |\n"
    out += "|---|---|---|---|---|" + "---|" * len(cols) + "\n"
    ours = [report["overall"], *(report["by_type"].get(t) for t in PAPER_TASK_TYPES)]
    for metric, key, digits in (("success", "success_rate", 2), ("steps", "steps_all", 1)):
        cells = [_fmt(g[key], digits) if g else "-" for g in ours]
        out += (f"| {label} | {meta.get('model', '?')} | {meta.get('split', '?')} "
                f"({report['overall']['tasks']} tasks) | 1 | {metric} | " + " | ".join(cells)
                + " |\n")
    for paper in PAPER_ROWS:
        for metric in ("success", "steps"):
            values = paper[metric]
            if values is None:
                continue
            cells = [_fmt(v, 2 if metric == "success" else 1) for v in values]
            out += (f"| {paper['method']} | {paper['model']} | {PAPER_SPLIT} | "
                    f"{paper['attempts']} | {metric} | " + " | ".join(cells) + " |\n")
    return out
