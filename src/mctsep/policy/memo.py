"""One model call per state: the prior and the critic's answer, remembered for one search.

A greedy rollout that passes through a state another simulation (or move) already decided asks
the same question again, and the answer cannot differ: the policy is a function of the state
(prompt) and the candidates, and the environment is deterministic. With the paper's budget most
rollout steps are such repeats (a new rollout from a child retraces its parent's), so the search
asks the model only the first time and only steps the engine after (issue #17).

Plain Python over the ``Policy`` protocol: any backend is memoised the same way. The memo lives as
long as the wrapper; ``search.mcts`` makes one per tree, which bounds it by the tree's states.
"""

from __future__ import annotations

from collections.abc import Sequence

from mctsep.core.state import State
from mctsep.policy.base import Policy, PolicyStats, greedy


class MemoPolicy:
    """``policy`` with its prior and critic remembered per (state, candidates); ``act`` is the
    argmax of the remembered prior, as :class:`Policy` defines it. Hits count in
    ``stats.memo_hits`` (the wrapped policy's stats where it has them)."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self.stats: PolicyStats = getattr(policy, "stats", None) or PolicyStats()
        self._priors: dict[tuple[State, tuple[str, ...]], list[float]] = {}
        self._critic: dict[State, float] = {}

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        key = (state, tuple(candidates))
        found = self._priors.get(key)
        if found is None:
            found = self._priors[key] = list(self.policy.prior(state, candidates))
        else:
            self.stats.memo_hits += 1
        return list(found)

    def act(self, state: State, candidates: Sequence[str]) -> str:
        return greedy(self.prior(state, candidates), candidates)

    def critic(self, state: State) -> float:
        found = self._critic.get(state)
        if found is None:
            found = self._critic[state] = float(self.policy.critic(state))
        else:
            self.stats.memo_hits += 1
        return found

    def __len__(self) -> int:
        return len(self._priors) + len(self._critic)
