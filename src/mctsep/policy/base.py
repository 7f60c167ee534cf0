"""What search, evaluation and training may assume about a policy, without importing a model.

``search/`` type-checks against :class:`Policy` and never imports torch or transformers, so a fake
policy in a unit test is an honest stand-in for the HF backend (``policy/hf.py``) or a future vLLM
one. Everything here is plain Python.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Protocol, runtime_checkable

from mctsep.core.errors import PolicyError  # noqa: F401  (re-exported)
from mctsep.core.state import State


@runtime_checkable
class Policy(Protocol):
    """pi_theta(a|s) over admissible candidates, its greedy action, and the self-critic."""

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        """Probabilities over ``candidates`` (same order, sums to 1)."""
        ...

    def act(self, state: State, candidates: Sequence[str]) -> str:
        """The argmax of :meth:`prior`; ties go to the first candidate."""
        ...

    def critic(self, state: State) -> float:
        """P("yes") / (P("yes") + P("no")): is this state worth expanding (paper, Expansion)."""
        ...


@runtime_checkable
class GenerativePolicy(Policy, Protocol):
    """A policy that can also write free text (WebShop search queries)."""

    def generate(self, state: State, max_new_tokens: int | None = None) -> str:
        """Greedy free-form reply to ``state`` (no candidate list in the prompt)."""
        ...

    def propose(self, state: State) -> list[str]:
        """Free-text actions for a page that takes text: the greedy reply first, then samples
        seeded by the state (the same state always gets the same proposals)."""
        ...


def greedy(probs: Sequence[float], candidates: Sequence[str]) -> str:
    """The argmax candidate, first one on ties (``max`` keeps the first maximum)."""
    if not candidates:
        raise ValueError("greedy() needs at least one candidate")
    best = max(range(len(candidates)), key=lambda i: probs[i])
    return candidates[best]


@dataclass(slots=True)
class PolicyStats:
    """Counters a benchmark can read: how much work the model did, and how much the cache saved.

    ``tokens_prefilled`` counts prompt tokens actually run through the model (after cache reuse);
    ``tokens_reused`` the prompt tokens served from the prefix cache instead; ``tokens_scored``
    the candidate-continuation tokens fed in the batched scoring forward; ``memo_hits`` the
    questions answered from a search's memo, which reach none of the others.
    """

    prior_calls: int = 0
    critic_calls: int = 0
    generate_calls: int = 0
    forwards: int = 0
    tokens_prefilled: int = 0
    tokens_reused: int = 0
    tokens_scored: int = 0
    tokens_generated: int = 0
    cache_hits: int = 0
    cache_misses: int = 0
    memo_hits: int = 0  # answers a search's policy.memo.Memo served without a model call

    @property
    def calls(self) -> int:
        return self.prior_calls + self.critic_calls + self.generate_calls

    def reset(self) -> None:
        for name in self.__slots__:  # type: ignore[attr-defined]
            setattr(self, name, 0)

    def as_dict(self) -> dict[str, int]:
        return {**asdict(self), "calls": self.calls}
