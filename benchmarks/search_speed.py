"""Search cost on real ALFWorld with the default model: fast restore vs reset + replay.

    ALFWORLD_DATA=... python benchmarks/search_speed.py [--tasks 2] [--preset paper]

Runs the same MCTS twice per task (valid_train, in order), once on the engine's fast restore and
once on an engine whose snapshots carry no fast-path payload, so every move around the tree is a
reset + replay. The search is deterministic, so both runs must build the same tree (checked);
the table shows seconds per task, env steps/s and policy calls/s for each, side by side.
"""

from __future__ import annotations

import argparse
import json
import time

import torch
from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.config import PolicyConfig, search_preset
from mctsep.envs.alfworld import AlfworldEnv, AlfworldTasks
from mctsep.envs.base import Snapshot, Step, Task
from mctsep.policy.backends.hf.policy import HFPolicy
from mctsep.search.extract import preference_pairs, success_trajectories
from mctsep.search.mcts import MCTS


class ReplayOnly:
    """The same engine, with snapshots stripped of their fast path: restore = reset + replay."""

    def __init__(self, env: AlfworldEnv) -> None:
        self.env = env

    def reset(self, task: Task) -> str:
        return self.env.reset(task)

    def step(self, action: str) -> Step:
        return self.env.step(action)

    def actions(self) -> list[str]:
        return self.env.actions()

    def snapshot(self) -> Snapshot:
        snap = self.env.snapshot()
        return Snapshot(snap.task, snap.actions)

    def restore(self, snapshot: Snapshot) -> None:
        self.env.restore(snapshot)

    def expert(self) -> list[str] | None:
        return self.env.expert()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=2)
    parser.add_argument("--split", default="valid_train")
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--max-steps", type=int, default=None, help="moves per episode")
    args = parser.parse_args()
    overrides = {} if args.max_steps is None else {"max_steps": args.max_steps}
    cfg = search_preset(args.preset, **overrides)
    console = Console()
    with console.status("loading the default model"):
        policy = HFPolicy.from_config(PolicyConfig())
    tasks = AlfworldTasks().tasks(args.split)[: args.tasks]
    rows = {}
    for mode in ("restore", "replay"):
        totals = {"seconds": 0.0, "env_steps": 0, "policy_calls": 0, "hard_resets": 0,
                  "B": 0, "P": 0}
        trees = []
        for task in tasks:
            engine = AlfworldEnv(max_steps=cfg.max_steps)
            env = engine if mode == "restore" else ReplayOnly(engine)
            policy.reset_cache()
            with console.status(f"{mode}: {task.id}"):
                start = time.perf_counter()
                tree = MCTS(env, policy, cfg).search(task)
                totals["seconds"] += time.perf_counter() - start
            totals["env_steps"] += int(tree.stats["env_steps"])
            totals["policy_calls"] += int(tree.stats["policy_calls"])
            totals["hard_resets"] += engine.hard_resets
            totals["B"] += len(success_trajectories(tree))
            totals["P"] += len(preference_pairs(tree, cfg.pair_margin))
            trees.append(json.dumps(tree.to_json()["nodes"]))
        rows[mode] = (totals, trees)
    same = rows["restore"][1] == rows["replay"][1]

    table = Table(title=f"MCTS ({args.preset}) on {len(tasks)} {args.split} games, SmolLM2-135M, "
                        f"{torch.get_num_threads()} torch threads")
    table.add_column("measure")
    for mode in rows:
        table.add_column(mode, justify="right")
    table.add_column("replay / restore", justify="right")
    n = len(tasks)

    def add(name: str, f, fmt: str = "{:.1f}", ratio: bool = True) -> None:
        a, b = f(rows["restore"][0]), f(rows["replay"][0])
        table.add_row(name, fmt.format(a), fmt.format(b), f"{b / a:.1f}x" if ratio and a else "")

    add("seconds / task", lambda t: t["seconds"] / n)
    add("env steps / s", lambda t: t["env_steps"] / t["seconds"])
    add("policy calls / s", lambda t: t["policy_calls"] / t["seconds"])
    add("env steps / task", lambda t: t["env_steps"] / n, "{:.0f}", ratio=False)
    add("policy calls / task", lambda t: t["policy_calls"] / n, "{:.0f}", ratio=False)
    add("engine resets (hard) / task", lambda t: t["hard_resets"] / n, "{:.0f}")
    add("|B| / task", lambda t: t["B"] / n, ratio=False)
    add("|P| / task", lambda t: t["P"] / n, ratio=False)
    print_table(console, table, machine=True)
    console.print(f"identical trees in both modes: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
