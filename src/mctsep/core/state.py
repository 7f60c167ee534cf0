"""The agent state s_t = (u, o_0, a_1, o_1, ..., a_t, o_t) of the paper, as immutable data.

It lives outside ``envs`` and ``policy`` because both sides speak it: the search builds states from
environment observations, the policy renders prompts from them. Immutability lets a tree node,
a cache key and a dataset row share one object without defensive copies.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class State:
    """A task's goal, its first observation, and the (action, observation) pairs since."""

    goal: str
    observation: str
    history: tuple[tuple[str, str], ...] = ()

    def child(self, action: str, observation: str) -> State:
        return State(self.goal, self.observation, (*self.history, (action, observation)))

    @property
    def depth(self) -> int:
        return len(self.history)

    @property
    def actions(self) -> tuple[str, ...]:
        return tuple(action for action, _ in self.history)

    @property
    def last_observation(self) -> str:
        return self.history[-1][1] if self.history else self.observation
