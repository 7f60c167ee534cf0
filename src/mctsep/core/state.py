"""The agent state s_t = (u, o_0, a_1, o_1, ..., a_t, o_t) of the paper, as immutable data.

It lives outside ``envs`` and ``policy`` because both sides speak it: the search builds states from
environment observations, the policy renders prompts from them. Immutability lets a tree node,
a cache key and a dataset row share one object without defensive copies.

A visual agent's state carries two more things (paper, section 3.3, selective state
representation):

* ``frames``: the frame of each observation o_0 .. o_t (an RGB image, or None where an
  observation had none). Like ``Observation.image`` they are left out of equality and hashing:
  comparing images would make every memo lookup cost a pixel comparison, and in a deterministic
  environment the text of a state's history already fixes its frames within one task.
* ``notes``: for each action a_i, the text tau_i the agent wrote with it (its "what_you_see"
  about the observation it acted on). Notes ARE part of equality: they are in the prompt, so
  two states that differ only in a note are asked different questions.

Both are empty tuples unless something was set, so a text agent's states are exactly what they
were before visual agents existed (same equality, hash and repr of the text fields).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True, slots=True)
class State:
    """A task's goal, its first observation, and the (action, observation) pairs since.

    ``notes[i]`` belongs to the action ``history[i][0]`` (empty tuple: none written);
    ``frames[i]`` to observation i, 0 being the first (empty tuple: no frames at all).
    """

    goal: str
    observation: str
    history: tuple[tuple[str, str], ...] = ()
    notes: tuple[str | None, ...] = ()
    frames: tuple[Any, ...] = field(default=(), compare=False, repr=False)

    def child(
        self, action: str, observation: str, frame: Any = None, note: str | None = None
    ) -> State:
        """The state after ``action``: ``observation`` (and its ``frame``) seen, ``note`` the
        text written with the action. Leaving both None keeps a text state text-only."""
        depth = len(self.history)
        notes = self.notes
        if note is not None or notes:
            notes = (*(notes or (None,) * depth), note)
        frames = self.frames
        if frame is not None or frames:
            frames = (*(frames or (None,) * (depth + 1)), frame)
        return State(self.goal, self.observation, (*self.history, (action, observation)),
                     notes, frames)

    def upto(self, depth: int) -> State:
        """The state after the first ``depth`` actions (its frames and notes cut alike)."""
        return State(self.goal, self.observation, self.history[:depth], self.notes[:depth],
                     self.frames[: depth + 1])

    @property
    def depth(self) -> int:
        return len(self.history)

    @property
    def actions(self) -> tuple[str, ...]:
        return tuple(action for action, _ in self.history)

    @property
    def last_observation(self) -> str:
        return self.history[-1][1] if self.history else self.observation

    @property
    def frame(self) -> Any:
        """The current observation's frame o_t, or None."""
        return self.frame_at(self.depth)

    def frame_at(self, index: int) -> Any:
        """Observation ``index``'s frame (0: the first observation), or None."""
        return self.frames[index] if index < len(self.frames) else None

    def note_at(self, index: int) -> str | None:
        """The note written with action ``index`` (0: the first action), or None."""
        return self.notes[index] if index < len(self.notes) else None
