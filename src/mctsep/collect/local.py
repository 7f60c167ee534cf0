"""Searches in this process: one environment, one policy, one task after the other."""

from __future__ import annotations

from mctsep.collect.base import Deliver, TaskFailure, fresh_cache
from mctsep.config import SearchConfig
from mctsep.core.types import Task
from mctsep.envs.base import Env
from mctsep.policy.base import Policy
from mctsep.search.mcts import MCTS


class InProcessSearcher:
    """One environment and one policy in this process, one task after the other."""

    def __init__(self, env: Env, policy: Policy, search: SearchConfig) -> None:
        self.policy = policy
        self.mcts = MCTS(env, policy, search)

    def run(self, tasks: list[Task], deliver: Deliver) -> list[TaskFailure]:
        for task in tasks:
            fresh_cache(self.policy)
            deliver(task, self.mcts.search(task), 1)
        return []
