"""Searches in this process: one policy, one task after the other or several in lockstep."""

from __future__ import annotations

from collections.abc import Callable

from mctsep.collect.base import Deliver, TaskFailure
from mctsep.config import SearchConfig
from mctsep.core.types import Task
from mctsep.envs.base import Env
from mctsep.policy.base import Policy, fresh_cache
from mctsep.search.lockstep import search_lockstep
from mctsep.search.mcts import MCTS


class InProcessSearcher:
    """One policy in this process; ``batch_tasks`` trees at once, each on its own environment
    (the first is ``env``, the others from ``make_env``)."""

    def __init__(
        self,
        env: Env,
        policy: Policy,
        search: SearchConfig,
        batch_tasks: int = 1,
        make_env: Callable[[], Env] | None = None,
    ) -> None:
        if batch_tasks > 1 and make_env is None:
            raise ValueError("batch_tasks > 1 needs make_env: one environment per tree")
        self.policy = policy
        envs = [env] + [make_env() for _ in range(batch_tasks - 1)] if make_env else [env]
        self.slots = [MCTS(e, policy, search) for e in envs]
        self.mcts = self.slots[0]

    def run(self, tasks: list[Task], deliver: Deliver) -> list[TaskFailure]:
        if len(self.slots) == 1:
            for task in tasks:
                fresh_cache(self.policy)
                deliver(task, self.mcts.search(task), 1)
            return []
        # The trees share the prompt cache (it only changes speed, and float32 rounding in the
        # last digits), so it is emptied once for the batch rather than per task.
        fresh_cache(self.policy)
        search_lockstep(self.slots, tasks, self.policy, lambda task, tree: deliver(task, tree, 1))
        return []
