"""Tasks per minute of MCTS collection with 1 worker (in this process) and N Ray workers.

    python benchmarks/search_scale.py [--tasks 8] [--workers 2] [--preset paper --max-steps 6]
                                      [--dtype float32|bfloat16]

The same tasks (generated games, test split) and the default model in both modes. 1 worker is
today's in-process path with every core's torch threads; N workers are Ray actors with the
cores split evenly between them. The clock runs from the call to the last tree, so the N-worker
column pays for starting Ray and loading N policies (shown in its own column too).

The trees' decisions (actions, visit counts, children) are compared too. Bit-equal trees are
only guaranteed at equal thread counts (the test suite checks 2 workers against 1 process, one
thread each): with 2 threads against 1, torch sums in another order and SmolLM2's priors move in
the 7th digit (0.4078994 vs 0.4078993, measured), which can flip a near-tie between two
candidates or the critic's threshold, after which two trees diverge.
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
from mctsep.collect import InProcessSearcher, collect
from mctsep.collect.ray_pool import RayPool, WorkerSpec
from mctsep.config import EnvConfig, ParallelConfig, PolicyConfig, search_preset
from mctsep.envs.alfworld import AlfworldEnv
from mctsep.envs.alfworld.generated import GeneratedTasks
from mctsep.policy.backends.hf.policy import HFPolicy


def trees(out: Path) -> list[list]:
    """Each tree's decisions: every node's action, visit count and children (not the floats)."""
    return [
        [(n["action"], n["visits"], n["children"]) for n in json.loads(p.read_text())["nodes"]]
        for p in sorted((out / "trees").iterdir())
    ]


def in_process(tasks, cfg, policy_cfg, out: Path, threads: int) -> dict[str, float]:
    torch.set_num_threads(threads)
    start = time.perf_counter()
    policy = HFPolicy.from_config(policy_cfg)
    searcher = InProcessSearcher(AlfworldEnv(max_steps=cfg.max_moves), policy, cfg)
    collect(searcher, tasks, cfg, policy_cfg, out)
    return {"seconds": time.perf_counter() - start, "startup": 0.0, "threads": threads}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--max-steps", type=int, default=6, help="moves per episode")
    parser.add_argument("--dtype", default="auto", choices=["auto", "float32", "bfloat16"],
                        help="the policy's dtype (bfloat16: 2.4x faster on AMX CPUs)")
    args = parser.parse_args()
    cfg = search_preset(args.preset, max_moves=args.max_steps)
    policy_cfg = PolicyConfig(dtype=args.dtype)
    tasks = GeneratedTasks().tasks("test")[: args.tasks]
    console = Console()
    cores = os.cpu_count() or 1
    rows: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        one, many = Path(tmp) / "one", Path(tmp) / "many"
        with console.status(f"1 worker, {cores} torch threads"):
            rows["1"] = in_process(tasks, cfg, policy_cfg, one, cores)
        if cores > 1:
            # The scaling of one process with its threads: how much of the machine the
            # in-process path already uses, i.e. what parallel workers can still add.
            with console.status("1 worker, 1 torch thread"):
                rows["1 (1 thread)"] = in_process(tasks, cfg, policy_cfg, Path(tmp) / "t1", 1)
        parallel = ParallelConfig(workers=args.workers)
        spec = WorkerSpec(EnvConfig(name="generated", max_steps=cfg.max_moves), policy_cfg, cfg)
        pool = RayPool(spec, parallel)
        with console.status(f"{args.workers} Ray workers"):
            start = time.perf_counter()
            collect(pool, tasks, cfg, policy_cfg, many)
            rows[str(args.workers)] = {"seconds": time.perf_counter() - start,
                                       "startup": pool.startup_seconds,
                                       "threads": max(1, cores // args.workers)}
        same = sum(a == b for a, b in zip(trees(one), trees(many), strict=True))
    n = len(tasks)
    table = Table(title=f"MCTS ({args.preset}, {args.max_steps} moves) on {n} generated games, "
                        f"SmolLM2-135M {args.dtype}, {cores} cores")
    table.add_column("workers")
    table.add_column("torch threads each", justify="right")
    table.add_column("wall s", justify="right")
    table.add_column("of which Ray start + policy loads", justify="right")
    table.add_column("tasks / min", justify="right")
    table.add_column("vs 1 worker", justify="right")
    base = n / rows["1"]["seconds"] * 60
    for name, r in rows.items():
        rate = n / r["seconds"] * 60
        table.add_row(name.split(" ")[0], str(int(r["threads"])), f"{r['seconds']:.0f}",
                      f"{r['startup']:.0f}", f"{rate:.2f}", f"{rate / base:.2f}x")
    print_table(console, table, machine=True)
    console.print(f"same search decisions in both modes: {same} / {n} trees (thread counts "
                  "differ: see the module docstring)", highlight=False)


if __name__ == "__main__":
    main()
