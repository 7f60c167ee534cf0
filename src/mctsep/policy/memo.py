"""One model call per state: the prior, the critic's answer, free-text proposals and the
policy's note (``Describer.describe``), remembered for one search.

A greedy rollout that passes through a state another simulation (or move) already decided asks
the same question again, and the answer cannot differ: the policy is a function of the state
(prompt) and the candidates, and the environment is deterministic. With the paper's budget most
rollout steps are such repeats (a new rollout from a child retraces its parent's), so the search
asks the model only the first time and only steps the engine after (issue #17).

Plain Python over the ``Policy`` protocol: any backend is memoised the same way. ``Memo`` is the
store (``search.mcts`` keeps one per tree, which bounds it by the tree's states); ``MemoPolicy``
puts it in front of a policy for callers that want a policy back.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from mctsep.core.state import State
from mctsep.policy.base import Describer, Policy, PolicyStats, greedy


class Memo:
    """Answers per question: (kind, state, candidates) -> the policy's answer, where kind is
    "prior", "critic", "propose" or "describe" (the search's ``Ask`` kinds). Every kind is a
    function of its key (greedy decisions; proposals and notes seeded or greedy), so one store
    serves them all, and a new kind of question needs no new method. Hits count in ``stats``."""

    def __init__(self, stats: PolicyStats | None = None) -> None:
        self.stats = stats if stats is not None else PolicyStats()
        self._answers: dict[tuple[str, State, tuple[str, ...]], Any] = {}

    def recall(self, kind: str, state: State, candidates: Sequence[str] = ()) -> Any | None:
        """The remembered answer (lists come back as fresh lists), or None."""
        found = self._answers.get((kind, state, tuple(candidates)))
        if found is None:
            return None
        self.stats.memo_hits += 1
        return list(found) if isinstance(found, tuple) else found

    def keep(self, kind: str, state: State, answer: Any, candidates: Sequence[str] = ()) -> None:
        """Remember ``answer`` (a list is stored as a tuple: a caller's later edit cannot reach
        the memo)."""
        stored = tuple(answer) if isinstance(answer, list) else answer
        self._answers[(kind, state, tuple(candidates))] = stored


class MemoPolicy:
    """``policy`` with its prior and critic remembered per (state, candidates); ``act`` is the
    argmax of the remembered prior, as :class:`Policy` defines it. Hits count in
    ``stats.memo_hits`` (the wrapped policy's stats where it has them)."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self.stats: PolicyStats = getattr(policy, "stats", None) or PolicyStats()
        self.memo = Memo(self.stats)

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        found = self.memo.recall("prior", state, candidates)
        if found is None:
            found = list(self.policy.prior(state, candidates))
            self.memo.keep("prior", state, found, candidates)
        return found

    def act(self, state: State, candidates: Sequence[str]) -> str:
        return greedy(self.prior(state, candidates), candidates)

    def critic(self, state: State) -> float:
        found = self.memo.recall("critic", state)
        if found is None:
            found = float(self.policy.critic(state))
            self.memo.keep("critic", state, found)
        return found


class DescribingMemoPolicy(MemoPolicy):
    """:class:`MemoPolicy` of a :class:`~mctsep.policy.base.Describer`, its notes remembered
    too. A class of its own so that only a describing policy's memo is a Describer."""

    def describe(self, state: State) -> str:
        found = self.memo.recall("describe", state)
        if found is None:
            found = self.policy.describe(state)  # type: ignore[attr-defined]
            self.memo.keep("describe", state, found)
        return found


def memoised(policy: Policy) -> MemoPolicy:
    """``policy`` behind a memo, a Describer exactly when ``policy`` is one."""
    if isinstance(policy, Describer):
        return DescribingMemoPolicy(policy)
    return MemoPolicy(policy)
