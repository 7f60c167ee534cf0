"""MCTS-guided data collection over many tasks: trees on disk, then B and P as TRL rows.

Layout of an output folder::

    trees/<task>.json       one search tree per task (written when its search finishes)
    trajectories.jsonl      B: one line per successful trajectory {task, actions, source}
    sft.jsonl, dpo.jsonl    B and P as TRL rows (train.datasets)
    summary.json            per-task cost and yield
    failures.json           tasks given up after a retry, with the reason (parallel runs only)

Trees are the source of truth: the JSONL files are re-derived from all trees at the end, so an
interrupted collection resumes by skipping tasks whose tree exists, and its rows are the same as
an uninterrupted run's. Searches run in this process (``collect``) or on Ray workers
(``mctsep.parallel``); either way only this module writes the folder.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

from mctsep.atomic import write_json
from mctsep.config import ParallelConfig, PolicyConfig, SearchConfig
from mctsep.envs.alfworld import GENERATED_PREFIX
from mctsep.envs.base import Env, Task
from mctsep.policy.base import Policy
from mctsep.search.extract import Preference, preference_pairs, success_trajectories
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
    attempts: int = 1  # searches started for this task (2: its first worker crashed or timed out)


@dataclass(frozen=True, slots=True)
class TaskFailure:
    """A task given up after its retry; it has no tree, so a resumed collection tries it again."""

    task: str
    reason: str
    attempts: int


# Called once per finished search: the task, its tree, and how many attempts it took.
Deliver = Callable[[Task, Tree, int], None]


class Searcher(Protocol):
    """Runs the searches of a collection: in this process, or spread over workers."""

    def run(self, tasks: list[Task], deliver: Deliver) -> list[TaskFailure]: ...


class InProcessSearcher:
    """One environment and one policy in this process, one task after the other."""

    def __init__(self, env: Env, policy: Policy, search: SearchConfig) -> None:
        self.policy = policy
        self.mcts = MCTS(env, policy, search)

    def run(self, tasks: list[Task], deliver: Deliver) -> list[TaskFailure]:
        for task in tasks:
            # Each task starts on an empty prompt cache, as on a fresh worker, so a task's tree
            # does not depend on which tasks the same process searched before it.
            reset = getattr(self.policy, "reset_cache", None)
            if reset is not None:
                reset()
            deliver(task, self.mcts.search(task), 1)
        return []


def make_searcher(
    parallel: ParallelConfig,
    env: str,
    max_steps: int,
    policy_cfg: PolicyConfig,
    search: SearchConfig,
    local: Callable[[], tuple[Env, Policy]],
    data_path: str | Path | None = None,
) -> Searcher:
    """Ray workers when ``parallel`` asks for them (each builds its own env and policy from
    ``policy_cfg``), else this process, whose env and policy ``local()`` builds only then."""
    if parallel.distributed:
        from mctsep.parallel import RayPool, worker_spec

        return RayPool(worker_spec(env, max_steps, policy_cfg, search, data_path), parallel)
    game, policy = local()
    return InProcessSearcher(game, policy, search)


def collect(
    tasks: Iterable[Task],
    env: Env,
    policy: Policy,
    search: SearchConfig,
    policy_cfg: PolicyConfig,
    out: Path,
    on_task: Callable[[TaskYield], None] | None = None,
) -> list[TaskYield]:
    """Search every task in this process (skipping those with a saved tree); write B and P."""
    return collect_with(InProcessSearcher(env, policy, search), tasks, search, policy_cfg, out,
                        on_task)


def collect_with(
    searcher: Searcher,
    tasks: Iterable[Task],
    search: SearchConfig,
    policy_cfg: PolicyConfig,
    out: Path,
    on_task: Callable[[TaskYield], None] | None = None,
) -> list[TaskYield]:
    """Like ``collect``, with the searches run by ``searcher``.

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
        tree.save(out / "trees" / tree_name(task))
        record(task, tree, False, attempts)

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
    write_json(out / "summary.json", [asdict(yields[t.id]) for t in done], indent=1)
    failed_path = out / "failures.json"
    if failures:
        write_json(failed_path, [asdict(f) for f in failures], indent=1)
    elif failed_path.exists():
        failed_path.unlink()  # an earlier run's failures, now searched
    return [yields[t.id] for t in done]


def read_failures(out: Path) -> list[TaskFailure]:
    path = out / "failures.json"
    if not path.exists():
        return []
    return [TaskFailure(**row) for row in json.loads(path.read_text())]


def pairs_of(tree: Tree, search: SearchConfig) -> list[Preference]:
    return preference_pairs(tree, search.pair_margin, search.pair_min_visits)


def summarise(tree: Tree, search: SearchConfig, resumed: bool, attempts: int = 1) -> TaskYield:
    s = tree.stats
    found = len(success_trajectories(tree))
    return TaskYield(
        task=tree.task.id,
        task_type=tree.task.task_type,
        won=bool(s.get("won", 0.0)),
        success_found=found > 0,
        trajectories=found,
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
    trajectories = [t for tree in trees for t in success_trajectories(tree)]
    pairs = [p for tree in trees for p in pairs_of(tree, search)]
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
