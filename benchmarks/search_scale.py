"""Tasks per minute of MCTS collection with 1 worker (in this process) and N Ray workers.

    python benchmarks/search_scale.py [--tasks 6] [--workers 2] [--preset paper --max-steps 4]

The same tasks (generated games, test split) and the default model in both modes. 1 worker is
today's in-process path with every core's torch threads; N workers are Ray actors with the
cores split evenly between them. The clock runs from the call to the last tree, so the N-worker
column pays for starting Ray and loading N policies (shown on its own line too). The trees of
both modes must be equal (checked): parallel search changes the speed, not the result.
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

from mctsep.collect import InProcessSearcher, collect_with
from mctsep.config import ParallelConfig, PolicyConfig, search_preset
from mctsep.envs.alfworld import AlfworldEnv
from mctsep.envs.generated import GeneratedTasks
from mctsep.parallel import RayPool, worker_spec
from mctsep.policy.hf import HFPolicy


def trees(out: Path) -> list[list]:
    return [json.loads(p.read_text())["nodes"] for p in sorted((out / "trees").iterdir())]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=6)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--max-steps", type=int, default=4, help="moves per episode")
    args = parser.parse_args()
    cfg = search_preset(args.preset, max_steps=args.max_steps)
    policy_cfg = PolicyConfig()
    tasks = GeneratedTasks().tasks("test")[: args.tasks]
    console = Console()
    cores = os.cpu_count() or 1
    results: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        one, many = Path(tmp) / "one", Path(tmp) / "many"
        torch.set_num_threads(cores)
        with console.status(f"1 worker, {cores} torch threads"):
            start = time.perf_counter()
            policy = HFPolicy.from_config(policy_cfg)
            searcher = InProcessSearcher(AlfworldEnv(max_steps=cfg.max_steps), policy, cfg)
            collect_with(searcher, tasks, cfg, policy_cfg, one)
            results["1"] = {"seconds": time.perf_counter() - start, "startup": 0.0}
        del policy, searcher
        parallel = ParallelConfig(workers=args.workers)
        pool = RayPool(worker_spec("generated", cfg.max_steps, policy_cfg, cfg), parallel)
        with console.status(f"{args.workers} Ray workers"):
            start = time.perf_counter()
            collect_with(pool, tasks, cfg, policy_cfg, many)
            results[str(args.workers)] = {"seconds": time.perf_counter() - start,
                                          "startup": pool.startup_seconds}
        same = trees(one) == trees(many)
    n = len(tasks)
    table = Table(title=f"MCTS ({args.preset}, {args.max_steps} moves) on {n} generated games, "
                        f"SmolLM2-135M, {cores} cores")
    table.add_column("workers")
    table.add_column("torch threads each", justify="right")
    table.add_column("wall s", justify="right")
    table.add_column("of which Ray start + policy loads", justify="right")
    table.add_column("tasks / min", justify="right")
    table.add_column("speed-up", justify="right")
    base = n / results["1"]["seconds"] * 60
    for workers, r in results.items():
        rate = n / r["seconds"] * 60
        threads = cores if workers == "1" else max(1, cores // int(workers))
        table.add_row(workers, str(threads), f"{r['seconds']:.0f}", f"{r['startup']:.0f}",
                      f"{rate:.2f}", f"{rate / base:.2f}x")
    console.print(table)
    console.print(f"identical trees in both modes: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
