"""Searches over many tasks: one ``Searcher`` interface, run here or on Ray workers; one writer.

    searcher = make_searcher(cfg.env, cfg.policy, cfg.search, cfg.parallel)
    yields = collect(searcher, tasks, cfg.search, cfg.policy, out)

``collect.writer`` alone writes the output folder; the searchers (``local``, ``ray_pool``) only
return trees, and import nothing above ``collect.base``.
"""

from __future__ import annotations

from collections.abc import Callable

from mctsep.collect.base import Deliver, Searcher, TaskFailure, TaskYield
from mctsep.collect.local import InProcessSearcher
from mctsep.collect.writer import (
    collect,
    pairs_of,
    read_failures,
    summarise,
    tree_name,
    write_datasets,
)
from mctsep.config import EnvConfig, ParallelConfig, PolicyConfig, SearchConfig
from mctsep.envs.base import Env
from mctsep.policy.base import Policy

__all__ = [
    "Deliver",
    "InProcessSearcher",
    "Searcher",
    "TaskFailure",
    "TaskYield",
    "collect",
    "make_searcher",
    "pairs_of",
    "read_failures",
    "summarise",
    "tree_name",
    "write_datasets",
]


def make_searcher(
    env: EnvConfig,
    policy: PolicyConfig,
    search: SearchConfig,
    parallel: ParallelConfig,
    build_policy: Callable[[PolicyConfig], Policy] | None = None,
    engine: Env | None = None,
) -> Searcher:
    """Ray workers when ``parallel`` asks for them (each builds its environment through the
    registry and its policy through the factory, from these same configs), else this process.

    In this process the environment is ``engine`` (or a new one) and the policy comes from
    ``build_policy(policy)`` (default: ``policy.factory.make_policy``); neither is built for Ray.
    """
    if parallel.distributed:
        from mctsep.collect.ray_pool import RayPool, WorkerSpec

        return RayPool(WorkerSpec(env, policy, search), parallel)
    from mctsep.envs.registry import make_env
    from mctsep.policy.factory import make_policy

    def new_game() -> Env:
        return make_env(env.name, max_steps=env.max_steps, mode=env.mode)

    game = engine if engine is not None else new_game()
    return InProcessSearcher(game, (build_policy or make_policy)(policy), search,
                             parallel.batch_tasks, new_game)
