"""MCTS-guided data collection over many tasks: trees on disk, then B and P as TRL rows.

Layout of an output folder::

    trees/<task>.json       one search tree per task (written when its search finishes)
    trajectories.jsonl      B: one line per successful trajectory {task, actions, source}
    sft.jsonl, dpo.jsonl    B and P as TRL rows (train.datasets)
    summary.json            per-task cost and yield

Trees are the source of truth: the JSONL files are re-derived from all trees at the end, so an
interrupted collection resumes by skipping tasks whose tree exists, and its rows are the same as
an uninterrupted run's.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from mctsep.atomic import write_json
from mctsep.config import PolicyConfig, SearchConfig
from mctsep.envs.alfworld import GENERATED_PREFIX
from mctsep.envs.base import Env, Task
from mctsep.policy.base import Policy
from mctsep.search.extract import preference_pairs, success_trajectories
from mctsep.search.mcts import MCTS
from mctsep.search.tree import Tree
from mctsep.train.datasets import dpo_rows, sft_rows, write_jsonl


def tree_name(task: Task) -> str:
    return task.slug + ".json"


@dataclass(frozen=True, slots=True)
class TaskYield:
    task: str
    task_type: str
    won: bool  # the episode the search played ended in a win
    success_found: bool  # some success anywhere in the tree (B not empty)
    trajectories: int
    pairs: int
    env_steps: int
    policy_calls: int
    seconds: float
    nodes: int
    resumed: bool


def collect(
    tasks: Iterable[Task],
    env: Env,
    policy: Policy,
    search: SearchConfig,
    policy_cfg: PolicyConfig,
    out: Path,
    on_task: Callable[[TaskYield], None] | None = None,
) -> list[TaskYield]:
    """Search every task (skipping those with a saved tree) and write B and P under ``out``."""
    (out / "trees").mkdir(parents=True, exist_ok=True)
    mcts = MCTS(env, policy, search)
    trees: list[Tree] = []
    yields: list[TaskYield] = []
    for task in tasks:
        path = out / "trees" / tree_name(task)
        resumed = path.exists()
        if resumed:
            tree = Tree.load(path)
        else:
            tree = mcts.search(task)
            tree.save(path)
        trees.append(tree)
        result = summarise(tree, search.pair_margin, resumed)
        yields.append(result)
        if on_task:
            on_task(result)
    write_datasets(trees, search, policy_cfg, out)
    write_json(out / "summary.json", [asdict(y) for y in yields], indent=1)
    return yields


def summarise(tree: Tree, margin: float, resumed: bool) -> TaskYield:
    s = tree.stats
    found = len(success_trajectories(tree))
    return TaskYield(
        task=tree.task.id,
        task_type=tree.task.task_type,
        won=bool(s.get("won", 0.0)),
        success_found=found > 0,
        trajectories=found,
        pairs=len(preference_pairs(tree, margin)),
        env_steps=int(s.get("env_steps", 0)),
        policy_calls=int(s.get("policy_calls", 0)),
        seconds=float(s.get("seconds", 0.0)),
        nodes=len(tree.nodes),
        resumed=resumed,
    )


def write_datasets(
    trees: list[Tree], search: SearchConfig, policy_cfg: PolicyConfig, out: Path
) -> tuple[int, int]:
    trajectories = [t for tree in trees for t in success_trajectories(tree)]
    pairs = [p for tree in trees for p in preference_pairs(tree, search.pair_margin)]
    write_jsonl(
        out / "trajectories.jsonl",
        ({"task": asdict(t.task), "actions": list(t.actions), "source": t.source}
         for t in trajectories),
    )
    write_jsonl(out / "sft.jsonl", sft_rows(trajectories, policy_cfg))
    write_jsonl(out / "dpo.jsonl", dpo_rows(pairs, policy_cfg))
    return len(trajectories), len(pairs)


def resolve_task(raw: dict[str, Any]) -> Task:
    """A task written on another machine: find its game under this machine's ALFWORLD_DATA."""
    task = Task(**raw)
    if task.source.startswith(GENERATED_PREFIX):
        return task
    root = os.environ.get("ALFWORLD_DATA")
    if root and (Path(root) / task.id).exists():
        return Task(task.id, task.goal, task.task_type, str(Path(root) / task.id), task.env)
    return task
