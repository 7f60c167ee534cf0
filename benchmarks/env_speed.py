"""Environment speed on real ALFWorld games: steps/s, and restore vs reset + replay.

    ALFWORLD_DATA=... python benchmarks/env_speed.py [--split valid_seen] [--games 6]

For one game of each task type: walk 20 steps (expert moves mixed with random ones), snapshot at
depths 5, 10 and 20, then return to each snapshot from the end of the walk, by fast restore
(averaged over many repeats) and by reset + replay of the action prefix (the fallback), measured
side by side in this one run. Prints one table.
"""

from __future__ import annotations

import argparse
import random
import statistics
import time

from rich.console import Console
from rich.table import Table

from mctsep.envs.alfworld import PAPER_TASK_TYPES, AlfworldEnv, AlfworldTasks
from mctsep.envs.base import Snapshot

DEPTHS = (5, 10, 20)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="valid_seen")
    parser.add_argument("--games", type=int, default=6, help="games (cycling over task types)")
    parser.add_argument("--fast-repeats", type=int, default=200)
    parser.add_argument("--replay-repeats", type=int, default=2)
    args = parser.parse_args()

    tasks = AlfworldTasks().tasks(args.split)
    by_type = {name: [t for t in tasks if t.task_type == name] for name in PAPER_TASK_TYPES}
    chosen = [by_type[PAPER_TASK_TYPES[i % 6]][i // 6] for i in range(args.games)]
    rng = random.Random(0)
    env = AlfworldEnv(max_steps=1000)
    step_times: list[float] = []
    fast: dict[int, list[float]] = {d: [] for d in DEPTHS}
    slow: dict[int, list[float]] = {d: [] for d in DEPTHS}
    console = Console()
    with console.status("measuring") as status:
        for task in chosen:
            status.update(f"{task.task_type}: {task.id}")
            env.reset(task)
            plan = env.expert() or []
            snaps: dict[int, Snapshot] = {}
            for depth in range(1, max(DEPTHS) + 1):
                options = [a for a in env.actions() if a not in ("help", "look", "inventory")]
                action = plan[depth - 1] if depth <= len(plan) - 1 else rng.choice(options)
                t0 = time.perf_counter()
                step = env.step(action)
                step_times.append(time.perf_counter() - t0)
                assert not step.done, "walk ended early; pick a longer max_steps"
                if depth in DEPTHS:
                    snaps[depth] = env.snapshot()
            end = env.snapshot()
            for depth, snap in snaps.items():
                for _ in range(args.fast_repeats):
                    env.restore(end)
                    t0 = time.perf_counter()
                    env.restore(snap)
                    fast[depth].append(time.perf_counter() - t0)
            # Replays last: each one starts a new engine epoch, which retires the fast snapshots.
            for depth, snap in snaps.items():
                for _ in range(args.replay_repeats):
                    t0 = time.perf_counter()
                    env.restore(Snapshot(snap.task, snap.actions))  # no payload: replay
                    slow[depth].append(time.perf_counter() - t0)

    table = Table(title=f"ALFWorld engine, {len(chosen)} games of {args.split}")
    for col in ("measure", "value"):
        table.add_column(col, justify="right" if col == "value" else "left")
    mean_step = statistics.fmean(step_times)
    table.add_row("steps / s (straight play)", f"{1 / mean_step:.1f}")
    table.add_row("ms / step (median)", f"{statistics.median(step_times) * 1e3:.1f}")
    console.print(table)
    cost = Table(title="returning to a state at depth d (from depth 20)")
    for col in ("depth", "restore ms", "reset + replay ms", "ratio"):
        cost.add_column(col, justify="right")
    for depth in DEPTHS:
        f_ms = statistics.median(fast[depth]) * 1e3
        s_ms = statistics.median(slow[depth]) * 1e3
        cost.add_row(str(depth), f"{f_ms:.3f}", f"{s_ms:.0f}", f"{s_ms / f_ms:,.0f}x")
    console.print(cost)


if __name__ == "__main__":
    main()
