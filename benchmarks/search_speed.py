"""Search throughput on real ALFWorld with the default model: each speed lever, side by side.

    ALFWORLD_DATA=... python benchmarks/search_speed.py [--tasks 8] [--max-moves 50]
        [--modes today,memo,trie,all,replay] [--dtype auto] [--adapter DIR] [--out FILE.json]

The same MCTS (the paper's budget: 3 simulations, lookahead 10, width 3) on a fixed stratified
sample of valid_train games, once per mode, in one run:

- ``today``: the path before issue #17 (no memo, each candidate's tokens fed apart);
- ``memo``: prior and critic remembered per state within a tree (``search.memoise``);
- ``trie``: candidates' shared token prefixes fed once (``HFPolicy.share_prefixes``);
- ``all``: memo and trie on, one tree at a time;
- ``lockstep``: ``all`` with ``--batch`` trees advanced together, their questions answered in one
  call per round (``search.lockstep``; ``parallel.batch_tasks``);
- ``replay`` (optional): ``all`` on an engine whose snapshots have no fast path, so each move
  around the tree is a reset + replay (issue #4's measurement of the engine's restore).

The table: seconds, model calls, memo hits and tokens per task, whether each mode built the same
trees as ``today`` (``Tree.decisions``: the same nodes, visits, values and moves; they must in
float32), and the share of the machine the forwards used: the
FLOPs they needed (2 x parameters x tokens, attention left out) per second against this
machine's own matmul rate in the same dtype, measured in the same run. Each task starts with an
empty prefix cache, so the modes see the same cold start.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.config import PolicyConfig, search_preset
from mctsep.core.machine import describe
from mctsep.core.sampling import stratified
from mctsep.envs.alfworld import AlfworldEnv, AlfworldTasks
from mctsep.envs.base import Snapshot, Step, Task
from mctsep.policy.backends.hf.policy import HFPolicy
from mctsep.search.lockstep import search_lockstep
from mctsep.search.mcts import MCTS

MODES = {  # name: (memoise, share_prefixes, fast restore, trees in lockstep)
    "today": (False, False, True, False),
    "memo": (True, False, True, False),
    "trie": (False, True, True, False),
    "all": (True, True, True, False),
    "lockstep": (True, True, True, True),
    "replay": (True, True, False, False),
}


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


@dataclass
class Totals:
    seconds: float = 0.0
    calls: int = 0
    memo_hits: int = 0
    tokens: int = 0  # prefilled + scored + generated: what the forwards processed
    env_steps: int = 0
    trees: list[str] = field(default_factory=list)


def matmul_rate(dtype: torch.dtype, seconds: float = 1.0, n: int = 1024) -> float:
    """FLOP/s of this machine's square matmuls in ``dtype`` (torch's threads as set)."""
    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    torch.mm(a, b)
    done, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        torch.mm(a, b)
        done += 1
    return 2 * n**3 * done / (time.perf_counter() - start)


def run_lockstep(policy: HFPolicy, tasks: list[Task], cfg, batch: int, console: Console) -> Totals:
    policy.share_prefixes = True
    policy.reset_cache()
    policy.stats.reset()
    slots = [MCTS(AlfworldEnv(max_steps=cfg.max_moves), policy, cfg) for _ in range(batch)]
    trees = {}

    def deliver(task: Task, tree) -> None:
        trees[task.id] = tree
        console.print(f"lockstep: {task.id} done, {len(tree.nodes)} nodes", highlight=False)

    start = time.perf_counter()
    with console.status(f"lockstep: {len(tasks)} tasks, {batch} at once"):
        search_lockstep(slots, tasks, policy, deliver)
    s = policy.stats
    return Totals(time.perf_counter() - start, s.calls, s.memo_hits,
                  s.tokens_prefilled + s.tokens_scored + s.tokens_generated,
                  sum(int(trees[t.id].stats["env_steps"]) for t in tasks),
                  [trees[t.id].decisions() for t in tasks])


def run_one(name: str, policy: HFPolicy, task: Task, cfg, totals: Totals, console: Console) -> None:
    """One tree of ``task`` in mode ``name`` (not lockstep), added to ``totals``."""
    memoise, share, fast, _ = MODES[name]
    mode_cfg = cfg.model_copy(update={"memoise": memoise})
    policy.share_prefixes = share
    engine = AlfworldEnv(max_steps=cfg.max_moves)
    env = engine if fast else ReplayOnly(engine)
    policy.reset_cache()
    policy.stats.reset()
    with console.status(f"{name}: {task.id}"):
        start = time.perf_counter()
        tree = MCTS(env, policy, mode_cfg).search(task)
        seconds = time.perf_counter() - start
    s = policy.stats
    totals.seconds += seconds
    totals.calls += s.calls
    totals.memo_hits += s.memo_hits
    totals.tokens += s.tokens_prefilled + s.tokens_scored + s.tokens_generated
    totals.env_steps += int(tree.stats["env_steps"])
    totals.trees.append(tree.decisions())
    console.print(f"{name}: {task.id} {seconds:.0f} s, {len(tree.nodes)} nodes", highlight=False)


def run_modes(
    modes: list[str], policy: HFPolicy, tasks: list[Task], cfg, batch: int, console: Console
) -> dict[str, Totals]:
    """Every mode on every task. The one-tree modes take turns task by task, so a load that
    comes and goes on the machine falls on all of them alike; lockstep (all tasks at once)
    runs last."""
    found = {name: Totals() for name in modes}
    for task in tasks:
        for name in modes:
            if not MODES[name][3]:
                run_one(name, policy, task, cfg, found[name], console)
    for name in modes:
        if MODES[name][3]:
            mode_cfg = cfg.model_copy(update={"memoise": MODES[name][0]})
            found[name] = run_lockstep(policy, tasks, mode_cfg, batch, console)
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=8)
    parser.add_argument("--split", default="valid_train")
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--max-moves", type=int, default=50, help="moves per episode")
    parser.add_argument("--modes", default="today,memo,trie,all,lockstep")
    parser.add_argument("--batch", type=int, default=8, help="trees at once in 'lockstep'")
    parser.add_argument("--dtype", default="auto", choices=["auto", "float32", "bfloat16"])
    parser.add_argument("--adapter", default=None, help="LoRA adapter on the default model")
    parser.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    args = parser.parse_args()
    modes = args.modes.split(",")
    unknown = [m for m in modes if m not in MODES]
    if unknown or "today" not in modes:
        parser.error(f"--modes: {unknown or 'today is required'} (known: {', '.join(MODES)})")
    cfg = search_preset(args.preset, max_moves=args.max_moves)
    console = Console()
    with console.status("loading the default model"):
        policy = HFPolicy.from_config(PolicyConfig(dtype=args.dtype, adapter=args.adapter))
    dtype = policy.model.dtype
    params = sum(p.numel() for n, p in policy.model.named_parameters() if "embed" not in n)
    tasks = stratified(AlfworldTasks().tasks(args.split), args.tasks, "search_speed")
    rate = matmul_rate(dtype)
    found = run_modes(modes, policy, tasks, cfg, args.batch, console)

    n = len(tasks)
    table = Table(title=f"MCTS ({args.preset}, {args.max_moves} moves) on {n} {args.split} "
                        f"games, SmolLM2-135M in {policy.dtype}, {torch.get_num_threads()} "
                        "torch threads")
    table.add_column("measure")
    for name in found:
        table.add_column(name, justify="right")
    base = found["today"]

    def same(t: Totals) -> str:
        return f"{sum(a == b for a, b in zip(t.trees, base.trees, strict=True))}/{n}"

    rows = {
        "seconds / task": lambda t: f"{t.seconds / n:.1f}",
        "speed-up vs today": lambda t: f"{base.seconds / t.seconds:.2f}x",
        "model calls / task": lambda t: f"{t.calls / n:.0f}",
        "memo hits / task": lambda t: f"{t.memo_hits / n:.0f}",
        "tokens / task": lambda t: f"{t.tokens / n:.0f}",
        "tokens / model call": lambda t: f"{t.tokens / max(t.calls, 1):.0f}",
        "env steps / task": lambda t: f"{t.env_steps / n:.0f}",
        "trees equal to today's": same,
        "share of matmul rate": lambda t: f"{2 * params * t.tokens / t.seconds / rate:.1%}",
    }
    for label, cell in rows.items():
        table.add_row(label, *(cell(t) for t in found.values()))
    print_table(console, table, machine=True)
    console.print(f"matmul rate in {policy.dtype}: {rate / 1e9:.1f} GFLOP/s; "
                  f"{params / 1e6:.0f}M non-embedding parameters", highlight=False)
    if args.out:
        args.out.write_text(json.dumps({
            "machine": describe(), "dtype": policy.dtype, "tasks": [t.id for t in tasks],
            "max_moves": args.max_moves, "matmul_flops": rate, "params": params,
            "modes": {k: {**vars(v), "trees": None} for k, v in found.items()}}, indent=1) + "\n")


if __name__ == "__main__":
    main()
