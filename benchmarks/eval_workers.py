"""Evaluation episodes per minute in this process and on N Ray workers (evaluate.workers).

    python benchmarks/eval_workers.py [--env alfworld] [--split valid_seen] [--tasks 8]
                                      [--workers 2] [--max-steps 30] [--adapter DIR]

The same tasks, model and adapter in each mode: one process with every core's torch threads
(how `mctsep run` evaluated before evaluations used the search's workers), one process with one
thread (how much of the machine the in-process path already uses), and N Ray actors with the
cores split between them. The clock runs from the call to the last episode, so the N-worker row
pays for starting Ray and loading N policies (its own column too). The episodes' actions are
compared across modes: equal at equal thread counts (tests/test_parallel.py), and at unequal
ones up to a float32 near-tie (benchmarks/search_scale.py's docstring).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.config import EnvConfig, ParallelConfig, PolicyConfig
from mctsep.envs.registry import make_env, task_source
from mctsep.evaluate import evaluate
from mctsep.evaluate.workers import play_workers
from mctsep.policy.factory import make_policy


def actions(out: Path) -> list[list[str]]:
    return [json.loads(p.read_text())["actions"] for p in sorted((out / "episodes").iterdir())]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="alfworld")
    parser.add_argument("--split", default="valid_seen")
    parser.add_argument("--tasks", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--max-steps", type=int, default=30)
    parser.add_argument("--adapter", default=None, help="a LoRA adapter folder (default: none)")
    args = parser.parse_args()
    env_cfg = EnvConfig(name=args.env, max_steps=args.max_steps)
    policy_cfg = PolicyConfig(adapter=args.adapter, dtype="float32")
    tasks = task_source(args.env, None).tasks(args.split)[: args.tasks]
    console = Console()
    cores = os.cpu_count() or 1
    rows: dict[str, dict[str, float]] = {}
    played: dict[str, list[list[str]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for threads in sorted({cores, 1}, reverse=True):
            name = f"1 process, {threads} thread{'s' * (threads > 1)}"
            with console.status(name):
                torch.set_num_threads(threads)
                start = time.perf_counter()
                game = make_env(args.env, max_steps=args.max_steps)
                evaluate(tasks, game, make_policy(policy_cfg), Path(tmp) / name,
                         args.max_steps)
                rows[name] = {"seconds": time.perf_counter() - start, "startup": 0.0,
                              "threads": threads}
                played[name] = actions(Path(tmp) / name)
        name = f"{args.workers} Ray workers"
        out = Path(tmp) / "workers"
        parallel = ParallelConfig(workers=args.workers)
        pool = play_workers(tasks, out, env_cfg, policy_cfg, args.max_steps, parallel)
        assert pool is not None, "--workers must be at least 2"
        with console.status(name):
            start = time.perf_counter()
            evaluate(tasks, None, None, out, args.max_steps, workers=pool)
            rows[name] = {"seconds": time.perf_counter() - start, "startup": pool.startup_seconds,
                          "threads": max(1, cores // args.workers)}
            played[name] = actions(out)
    n = len(tasks)
    steps = sum(len(a) for a in played[name])
    table = Table(title=f"{n} {args.env} {args.split} episodes ({steps} steps), SmolLM2-135M "
                        f"float32{' + adapter' if args.adapter else ''}, {cores} cores")
    for column in ("mode", "torch threads each", "wall s", "of which Ray start + policy loads",
                   "episodes / min", "vs 1 process", "same actions as 1 process"):
        table.add_column(column, justify="left" if column == "mode" else "right")
    first = next(iter(rows))
    base = n / rows[first]["seconds"] * 60
    for mode, r in rows.items():
        rate = n / r["seconds"] * 60
        same = sum(a == b for a, b in zip(played[first], played[mode], strict=True))
        table.add_row(mode, str(int(r["threads"])), f"{r['seconds']:.0f}", f"{r['startup']:.0f}",
                      f"{rate:.2f}", f"{rate / base:.2f}x", f"{same} / {n}")
    print_table(console, table, machine=True)


if __name__ == "__main__":
    main()
