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


@runtime_checkable
class Describer(Protocol):
    """A policy that writes, with each action, what it sees (paper, section 3.3: tau_t).

    A vision-language policy answers ``{"what_you_see": tau_t, "action": a_t}``; the search and
    evaluation ask :meth:`describe` once per state and keep the text with the action taken
    (``State.child(..., note=...)``), so later prompts show the note in place of the frame.
    Text policies do not implement it, and their states carry no notes.
    """

    def describe(self, state: State) -> str:
        """The greedy "what_you_see" for ``state``'s current observation (its frame)."""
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

    A vision-language policy also counts its notes (``describe_calls``: generated, not
    remembered) and how each free reply it read was understood (``policy.replies``):
    ``replies_*`` how the reply's JSON was found (whole, the first {...}, key patterns, not at
    all) and ``actions_*`` how its action met the admissible set (verbatim, up to case and
    spacing, by fuzzy match, or not at all: the fallback). A report reads how often the
    fallback fired off ``actions_fallback`` and ``replies_unparsed``.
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
    describe_calls: int = 0  # notes generated (Describer.describe), remembered ones not counted
    replies_json: int = 0  # the whole reply was a JSON object
    replies_braced: int = 0  # the first {...} in the reply was
    replies_regex: int = 0  # found by the keys' patterns only
    replies_unparsed: int = 0  # no key found: the whole reply taken as the action
    actions_exact: int = 0  # the action was an admissible one verbatim
    actions_normalised: int = 0  # ... up to case, spacing and a trailing period
    actions_fuzzy: int = 0  # the closest admissible one above the threshold
    actions_fallback: int = 0  # nothing close enough: the fallback action

    @property
    def calls(self) -> int:
        return self.prior_calls + self.critic_calls + self.generate_calls + self.describe_calls

    def reset(self) -> None:
        for name in self.__slots__:  # type: ignore[attr-defined]
            setattr(self, name, 0)

    def as_dict(self) -> dict[str, int]:
        return {**asdict(self), "calls": self.calls}


def fresh_cache(policy: object) -> None:
    """Empty a policy's prompt cache (where it has one) before a task, so what a task yields (a
    tree, an episode) does not depend on which tasks the same process ran before it."""
    reset = getattr(policy, "reset_cache", None)
    if reset is not None:
        reset()
