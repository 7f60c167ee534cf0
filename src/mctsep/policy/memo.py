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

from mctsep.core.state import State
from mctsep.policy.base import Describer, Policy, PolicyStats, greedy


class Memo:
    """Priors per (state, candidates); critic answers, proposals and notes per state; hits
    count in ``stats``."""

    def __init__(self, stats: PolicyStats | None = None) -> None:
        self.stats = stats if stats is not None else PolicyStats()
        self._priors: dict[tuple[State, tuple[str, ...]], list[float]] = {}
        self._critic: dict[State, float] = {}
        self._proposals: dict[State, list[str]] = {}
        self._notes: dict[State, str] = {}

    def prior(self, state: State, candidates: Sequence[str]) -> list[float] | None:
        found = self._priors.get((state, tuple(candidates)))
        if found is not None:
            self.stats.memo_hits += 1
            return list(found)
        return None

    def keep_prior(self, state: State, candidates: Sequence[str], probs: Sequence[float]) -> None:
        self._priors[(state, tuple(candidates))] = list(probs)

    def critic(self, state: State) -> float | None:
        found = self._critic.get(state)
        if found is not None:
            self.stats.memo_hits += 1
        return found

    def keep_critic(self, state: State, value: float) -> None:
        self._critic[state] = float(value)

    def proposals(self, state: State) -> list[str] | None:
        """Free-text proposals (``GenerativePolicy.propose``: seeded by the state, so fixed)."""
        found = self._proposals.get(state)
        if found is not None:
            self.stats.memo_hits += 1
            return list(found)
        return None

    def keep_proposals(self, state: State, replies: Sequence[str]) -> None:
        self._proposals[state] = list(replies)

    def note(self, state: State) -> str | None:
        """The note a describing policy wrote for ``state`` (its greedy what_you_see: fixed)."""
        found = self._notes.get(state)
        if found is not None:
            self.stats.memo_hits += 1
        return found

    def keep_note(self, state: State, note: str) -> None:
        self._notes[state] = note


class MemoPolicy:
    """``policy`` with its prior and critic remembered per (state, candidates); ``act`` is the
    argmax of the remembered prior, as :class:`Policy` defines it. Hits count in
    ``stats.memo_hits`` (the wrapped policy's stats where it has them)."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self.stats: PolicyStats = getattr(policy, "stats", None) or PolicyStats()
        self.memo = Memo(self.stats)

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        found = self.memo.prior(state, candidates)
        if found is None:
            found = list(self.policy.prior(state, candidates))
            self.memo.keep_prior(state, candidates, found)
        return found

    def act(self, state: State, candidates: Sequence[str]) -> str:
        return greedy(self.prior(state, candidates), candidates)

    def critic(self, state: State) -> float:
        found = self.memo.critic(state)
        if found is None:
            found = float(self.policy.critic(state))
            self.memo.keep_critic(state, found)
        return found


class DescribingMemoPolicy(MemoPolicy):
    """:class:`MemoPolicy` of a :class:`~mctsep.policy.base.Describer`, its notes remembered
    too. A class of its own so that only a describing policy's memo is a Describer."""

    def describe(self, state: State) -> str:
        found = self.memo.note(state)
        if found is None:
            found = self.policy.describe(state)  # type: ignore[attr-defined]
            self.memo.keep_note(state, found)
        return found


def memoised(policy: Policy) -> MemoPolicy:
    """``policy`` behind a memo, a Describer exactly when ``policy`` is one."""
    if isinstance(policy, Describer):
        return DescribingMemoPolicy(policy)
    return MemoPolicy(policy)
