"""``mctsep demo``: the README's main job on the embedded default.

Until the training loop lands (issue 5) the demo shows the environment layer end to end: the
embedded generated games (or ALFWorld's valid_seen when ALFWORLD_DATA is set) played on the real
engine by their expert plans, and the cost of returning to an earlier state by restore versus
reset + replay, measured side by side.
"""

from __future__ import annotations

import os
import time
from collections import Counter

import typer
from rich.console import Console
from rich.table import Table

from mctsep.envs.alfworld import PAPER_TASK_TYPES
from mctsep.envs.base import Snapshot
from mctsep.envs.expert_replay import replay_expert
from mctsep.envs.registry import make_env, task_source

console = Console()


def demo(
    per_type: int = typer.Option(2, help="Tasks per task type."),
    env: str | None = typer.Option(
        None, help="alfworld or generated (default: alfworld when ALFWORLD_DATA is set)."
    ),
) -> None:
    """Run the main job on the embedded default."""
    env = env or ("alfworld" if os.environ.get("ALFWORLD_DATA") else "generated")
    split = "valid_seen" if env == "alfworld" else "test"
    source = task_source(env)
    chosen, seen = [], Counter()
    for task in source.tasks(split):
        if seen[task.task_type] < per_type:
            chosen.append(task)
            seen[task.task_type] += 1
    game = make_env(env)
    table = Table(title=f"{env} {split}: expert plans on the real engine")
    for col in ("task type", "task", "steps", "won", "restore ms", "replay ms", "ratio"):
        table.add_column(col, justify="left" if col in ("task type", "task") else "right")
    order = {name: i for i, name in enumerate(PAPER_TASK_TYPES)}
    with console.status("playing") as status:
        for task in sorted(chosen, key=lambda t: order[t.task_type]):
            status.update(f"playing {task.id}")
            result = replay_expert(game, task)
            snap = game.snapshot()
            t0 = time.perf_counter()
            game.restore(snap)
            fast = time.perf_counter() - t0
            t0 = time.perf_counter()
            game.restore(Snapshot(snap.task, snap.actions))  # no payload: reset + replay
            slow = time.perf_counter() - t0
            table.add_row(
                task.task_type, task.goal, str(result.steps), "yes" if result.won else "no",
                f"{fast * 1e3:.2f}", f"{slow * 1e3:.0f}", f"{slow / fast:,.0f}x",
            )
    console.print(table)
