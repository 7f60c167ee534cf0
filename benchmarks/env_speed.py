"""Environment speed on real games: steps/s, and restore vs reset + replay.

    ALFWORLD_DATA=... python benchmarks/env_speed.py [--split valid_seen] [--games 6]
    WEBSHOP_DATA=... python benchmarks/env_speed.py --env webshop [--games 50]

For one game of each task type: walk 20 steps (expert moves mixed with random ones), snapshot at
depths 5, 10 and 20, then return to each snapshot from the end of the walk, by fast restore
(averaged over many repeats) and by reset + replay of the action prefix (the fallback), measured
side by side in this one run. Prints one table.

WebShop (``--env webshop``, test goals): the first load (catalogue, goals, search index), a
reset, the search engine's latency on goal instructions it has not seen, steps/s of a seeded
walk (expert moves mixed with random clicks, searches included), and restore vs reset + replay
of a snapshot at depth 5 (the page state is plain data).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import time

from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.envs.alfworld import PAPER_TASK_TYPES, AlfworldEnv, AlfworldTasks
from mctsep.envs.base import Snapshot

DEPTHS = (5, 10, 20)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="valid_seen")
    parser.add_argument("--games", type=int, default=6, help="games (cycling over task types)")
    parser.add_argument("--fast-repeats", type=int, default=200)
    parser.add_argument("--replay-repeats", type=int, default=2)
    parser.add_argument("--steps-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--env", default="alfworld", choices=["alfworld", "webshop"])
    args = parser.parse_args()
    if args.env == "webshop":
        webshop(args.games if args.games != 6 else 50, args.fast_repeats)
        return
    if args.steps_only:
        print(json.dumps(straight_play(args.split, args.games)))
        return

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
                before = env.snapshot()
                while True:
                    t0 = time.perf_counter()
                    step = env.step(action)
                    step_times.append(time.perf_counter() - t0)
                    if not step.done:
                        break
                    env.restore(before)  # the walk must stay open to depth 20: not that one
                    options.remove(action)
                    action = rng.choice(options)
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

    # The engine speedups patch textworld process-wide: the unpatched engine runs in a child.
    env_vars = {**os.environ, "MCTSEP_ENGINE_SPEEDUPS": "0"}
    child = subprocess.run(
        [sys.executable, __file__, "--steps-only", "--split", args.split, "--games",
         str(args.games)], capture_output=True, text=True, env=env_vars, check=True,
    )
    unpatched = json.loads(child.stdout)
    patched = straight_play(args.split, args.games)
    table = Table(title=f"ALFWorld engine, straight play on {len(chosen)} games of {args.split}")
    for col in ("measure", "textworld as is", "with mctsep's memoisation", "ratio"):
        table.add_column(col, justify="left" if col == "measure" else "right")
    for name in ("steps / s", "load + reset s"):
        a, b = unpatched[name], patched[name]
        ratio = b / a if name == "steps / s" else a / b
        table.add_row(name, f"{a:.2f}", f"{b:.2f}", f"{ratio:.1f}x")
    print_table(console, table, machine=True)
    cost = Table(title="returning to a state at depth d (from depth 20), memoised engine")
    for col in ("depth", "restore ms", "reset + replay ms", "ratio"):
        cost.add_column(col, justify="right")
    for depth in DEPTHS:
        f_ms = statistics.median(fast[depth]) * 1e3
        s_ms = statistics.median(slow[depth]) * 1e3
        cost.add_row(str(depth), f"{f_ms:.3f}", f"{s_ms:.0f}", f"{s_ms / f_ms:,.0f}x")
    print_table(console, cost, machine=True)


def straight_play(split: str, games: int) -> dict[str, float]:
    """Steps/s of a seeded random walk and the load + reset time, in this process's engine."""
    tasks = AlfworldTasks().tasks(split)
    rng = random.Random(1)
    env = AlfworldEnv(max_steps=1000)
    steps, step_s, load_s = 0, 0.0, 0.0
    for task in tasks[:: max(1, len(tasks) // games)][:games]:
        t0 = time.perf_counter()
        env.reset(task)
        load_s += time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(15):
            if env.step(rng.choice(env.actions())).done:
                break
            steps += 1
        step_s += time.perf_counter() - t0
    return {"steps / s": steps / step_s, "load + reset s": load_s / games}


def webshop(games: int, repeats: int) -> None:
    """The WebShop table (module docstring); the walk never buys (a purchase adds the reward)."""
    from mctsep.envs.webshop import WebShopEnv, WebShopTasks
    from mctsep.envs.webshop.engine import world

    console = Console()
    t0 = time.perf_counter()
    tasks = WebShopTasks().tasks("test")[:games]
    env = WebShopEnv()
    env.reset(tasks[0])
    engine = world().search_engine  # the index is built on first use
    load_s = time.perf_counter() - t0
    resets, searches, steps, fast, slow = [], [], [], [], []
    rng = random.Random(0)
    for task in tasks:
        t0 = time.perf_counter()
        env.reset(task)
        resets.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        engine.search(task.goal + f" {task.source}", k=50)  # a query no cache has seen
        searches.append(time.perf_counter() - t0)
        plan = env.expert() or []
        snap = None
        for depth in range(12):
            options = [a for a in env.actions() if a != "click[buy now]"] or env.actions()
            action = plan[depth] if depth < len(plan) - 1 and rng.random() < 0.5 else \
                rng.choice(options)
            t0 = time.perf_counter()
            done = env.step(action).done
            steps.append(time.perf_counter() - t0)
            if depth == 4:
                snap = env.snapshot()
            if done:
                break
        if snap is None:
            continue
        for _ in range(repeats):
            t0 = time.perf_counter()
            env.restore(snap)
            fast.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        env.restore(Snapshot(snap.task, snap.actions))
        slow.append(time.perf_counter() - t0)
    table = Table(title=f"WebShop engine on {len(tasks)} test goals")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_row("first load: catalogue, goals, search index (s)", f"{load_s:.2f}")
    table.add_row("reset (ms, median)", f"{statistics.median(resets) * 1e3:.3f}")
    table.add_row("search, 50 results, unseen query (ms, median)",
                  f"{statistics.median(searches) * 1e3:.2f}")
    table.add_row("steps / s (walk, searches included)", f"{len(steps) / sum(steps):.0f}")
    if fast:
        f_ms, s_ms = statistics.median(fast) * 1e3, statistics.median(slow) * 1e3
        table.add_row("return to depth 5: restore (ms)", f"{f_ms:.4f}")
        table.add_row("return to depth 5: reset + replay (ms)", f"{s_ms:.2f}")
        table.add_row("restore vs replay", f"{s_ms / f_ms:,.0f}x")
    print_table(console, table, machine=True)


if __name__ == "__main__":
    main()
