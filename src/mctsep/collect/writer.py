"""MCTS-guided data collection over many tasks: trees on disk, then B and P as TRL rows.

Layout of an output folder::

    trees/<task>.json       one search tree per task (written when its search finishes)
    frames/<sha>.png        a visual environment's frames, named by content, which the trees
                            and the rows reference (written with each tree)
    trajectories.jsonl      B: one line per successful trajectory {task, actions, source}
    sft.jsonl, dpo.jsonl    B and P as TRL rows (train.datasets)
    summary.json            per-task cost and yield
    failures.json           tasks given up after a retry, with the reason (parallel runs only)

Trees are the source of truth: the JSONL files are re-derived from all trees at the end, so an
interrupted collection resumes by skipping tasks whose tree exists, and its rows are the same as
an uninterrupted run's. Searches run in this process (``collect.local``) or on Ray
workers (``collect.ray_pool``); either way only this module writes the folder.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import asdict
from pathlib import Path

from mctsep.collect.base import Searcher, TaskFailure, TaskYield
from mctsep.config import PolicyConfig, SearchConfig
from mctsep.core import failpoints
from mctsep.core.atomic import write_json
from mctsep.core.files import read_json
from mctsep.core.frames import FrameStore
from mctsep.core.types import Task
from mctsep.envs.registry import slug_of
from mctsep.search.extract import (
    Preference,
    Trajectory,
    b_trajectories,
    preference_pairs,
    success_trajectories,
)
from mctsep.search.tree import Tree
from mctsep.train.datasets import dpo_rows, sft_rows, write_jsonl


def tree_name(task: Task) -> str:
    return slug_of(task) + ".json"


def frames_dir(out: Path) -> Path:
    """Where a collection keeps its frames: ``frames/`` beside ``trees/``."""
    return out / "frames"


def collect(
    searcher: Searcher,
    tasks: Iterable[Task],
    search: SearchConfig,
    policy_cfg: PolicyConfig,
    out: Path,
    on_task: Callable[[TaskYield], None] | None = None,
) -> list[TaskYield]:
    """Search every task with ``searcher`` (skipping those with a saved tree); write B and P.

    Only this function writes: a tree when its search finishes, the datasets and summary.json
    (in task order, whatever order the searches finished in) at the end, and failures.json
    when some task was given up. So a task is never written twice, and the rows of a parallel
    collection are those of a sequential one.
    """
    tasks = list(tasks)
    (out / "trees").mkdir(parents=True, exist_ok=True)
    trees: dict[str, Tree] = {}
    yields: dict[str, TaskYield] = {}

    def record(task: Task, tree: Tree, resumed: bool, attempts: int) -> None:
        trees[task.id] = tree
        yields[task.id] = summarise(tree, search, resumed, attempts)
        if on_task:
            on_task(yields[task.id])

    def deliver(task: Task, tree: Tree, attempts: int) -> None:
        tree.save(out / "trees" / tree_name(task), frames_dir(out))
        record(task, tree, False, attempts)
        failpoints.reached("collect.task")

    pending = []
    for task in tasks:
        path = out / "trees" / tree_name(task)
        if path.exists():
            record(task, Tree.load(path), True, 0)
        else:
            pending.append(task)
    failures = searcher.run(pending, deliver) if pending else []
    done = [t for t in tasks if t.id in trees]
    write_datasets([trees[t.id] for t in done], search, policy_cfg, out)
    failed_path = out / "failures.json"
    if failures:
        write_json(failed_path, [asdict(f) for f in failures], indent=1)
    elif failed_path.exists():
        failed_path.unlink()  # an earlier run's failures, now searched
    # Last: summary.json is the marker of a finished collection (pipeline.Pipeline.search).
    write_json(out / "summary.json", [asdict(yields[t.id]) for t in done], indent=1)
    return [yields[t.id] for t in done]


def read_failures(out: Path) -> list[TaskFailure]:
    path = out / "failures.json"
    if not path.exists():
        return []
    return [TaskFailure(**row) for row in read_json(path, list, "delete it (a search retries "
                                                     "every task without a tree)")]


def b_of(tree: Tree, search: SearchConfig,
         found: list[Trajectory] | None = None) -> list[Trajectory]:
    return b_trajectories(tree, search.b_rule, found)


def pairs_of(tree: Tree, search: SearchConfig) -> list[Preference]:
    return preference_pairs(tree, search.pair_margin, search.pair_min_visits,
                            search.pair_rule)


def summarise(tree: Tree, search: SearchConfig, resumed: bool, attempts: int = 1) -> TaskYield:
    s = tree.stats
    found = success_trajectories(tree)
    return TaskYield(
        task=tree.task.id,
        task_type=tree.task.task_type,
        won=bool(s.get("won", 0.0)),
        success_found=bool(found),
        trajectories=len(b_of(tree, search, found)),  # |B| under search.b_rule
        pairs=len(pairs_of(tree, search)),
        env_steps=int(s.get("env_steps", 0)),
        policy_calls=int(s.get("policy_calls", 0)),
        seconds=float(s.get("seconds", 0.0)),
        nodes=len(tree.nodes),
        resumed=resumed,
        attempts=attempts,
    )


def write_datasets(
    trees: list[Tree], search: SearchConfig, policy_cfg: PolicyConfig, out: Path
) -> tuple[int, int]:
    trajectories = [t for tree in trees for t in b_of(tree, search)]
    pairs = [p for tree in trees for p in pairs_of(tree, search)]
    write_jsonl(
        out / "trajectories.jsonl",
        ({"task": asdict(t.task), "actions": list(t.actions), "source": t.source}
         for t in trajectories),
    )
    frames = FrameStore(frames_dir(out))
    write_jsonl(out / "sft.jsonl", sft_rows(trajectories, policy_cfg, frames))
    write_jsonl(out / "dpo.jsonl", dpo_rows(pairs, policy_cfg, frames))
    return len(trajectories), len(pairs)


