"""Searches in this process: one environment, one policy, one task after the other."""

from __future__ import annotations

from mctsep.collect.base import Deliver, TaskFailure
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
            # Each task starts on an empty prompt cache, as on a fresh worker, so a task's tree
            # does not depend on which tasks the same process searched before it.
            reset = getattr(self.policy, "reset_cache", None)
            if reset is not None:
                reset()
            deliver(task, self.mcts.search(task), 1)
        return []
