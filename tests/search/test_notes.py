"""Notes and frames in the search (and evaluation) without a model: a scripted describing policy
on the fake world, whose steps carry frames. A text policy's tree is what it was (the golden
tree guards that byte for byte); a describing one's nodes and rollouts carry the notes it wrote,
and its states the frames the environment showed."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from mctsep.config import SearchConfig
from mctsep.core.state import State
from mctsep.core.types import Observation
from mctsep.evaluate.play import play
from mctsep.search.extract import success_trajectories
from mctsep.search.lockstep import search_lockstep
from mctsep.search.mcts import MCTS
from mctsep.search.tree import Tree
from tests.search.fakes import TASK, FakeEnv, FakePolicy

CFG = SearchConfig(simulations=3, max_depth=4, width=3, max_moves=4, seed=3, gamma=0.9)


def frame_of(text: str) -> np.ndarray:
    """A 2 x 2 frame whose pixels spell the observation's length (enough to tell frames)."""
    return np.full((2, 2, 3), len(text) % 256, dtype=np.uint8)


class VisualFakeEnv(FakeEnv):
    """The fake world with a frame on every observation (``observation()`` after a reset)."""

    def reset(self, task):
        self._text = super().reset(task)
        return self._text

    def step(self, action):
        step = super().step(action)
        self._text = step.observation
        return replace(step, image=frame_of(step.observation))

    def observation(self) -> Observation:
        return Observation(self._text, frame_of(self._text))


class DescribingPolicy(FakePolicy):
    """FakePolicy that also writes a note per state (``policy.base.Describer``)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.described: list[State] = []

    def describe(self, state: State) -> str:
        self.described.append(state)
        assert state.frame is not None, "every state the search builds has its frame"
        return f"seen {state.depth}: {state.last_observation}"

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        assert len(state.notes) in (0, state.depth)
        return super().prior(state, candidates)


def _note(state: State) -> str:
    return f"seen {state.depth}: {state.last_observation}"


def test_a_describing_policys_tree_carries_notes_and_frames() -> None:
    policy = DescribingPolicy()
    tree = MCTS(VisualFakeEnv(max_steps=6), policy, CFG).search(TASK)
    visited = [i for i, n in enumerate(tree.nodes) if n.visited]
    assert len(visited) > 3
    for index in visited:
        state = tree.state(index)
        assert len(state.frames) == state.depth + 1 and state.frame is not None
        assert int(state.frame[0, 0, 0]) == len(state.last_observation) % 256
        for i in range(state.depth):  # the note with each action is its parent state's
            assert state.notes[i] == _note(state.upto(i))
    # asked once per state: the memo answers repeats
    assert len(policy.described) == len(set(policy.described))
    data = json.loads(json.dumps(tree.to_json()))
    noted = [n for n in data["nodes"] if n.get("note")]
    assert noted and all("frames" not in n for n in data["nodes"])
    assert any(r.get("notes") for n in data["nodes"] for r in n["rollouts"])
    again = Tree.from_json(data)
    assert [n.note for n in again.nodes] == [n.note for n in tree.nodes]
    won = [t for t in success_trajectories(tree) if t.source == "rollout"]
    for trajectory in won:
        assert all(note is not None for note in trajectory.state.notes)


def test_a_text_policy_writes_no_notes_and_its_json_has_no_note_keys() -> None:
    tree = MCTS(VisualFakeEnv(max_steps=6), FakePolicy(), CFG).search(TASK)
    data = tree.to_json()
    assert all("note" not in n for n in data["nodes"])
    assert all("notes" not in r for n in data["nodes"] for r in n["rollouts"])
    assert all(tree.state(i).notes == () for i, n in enumerate(tree.nodes) if n.visited)
    assert tree.state(tree.moves[-1]).frame is not None  # frames come from the environment
    plain = MCTS(FakeEnv(max_steps=6), FakePolicy(), CFG).search(TASK)
    assert plain.images == {} and plain.state(plain.moves[-1]).frames == ()
    assert plain.decisions() == tree.decisions()


def test_lockstep_answers_describe_questions_one_by_one() -> None:
    trees: list[Tree] = []
    searches = [MCTS(VisualFakeEnv(max_steps=6), DescribingPolicy(), CFG) for _ in range(2)]
    search_lockstep(searches, [TASK, TASK], DescribingPolicy(), lambda t, tree: trees.append(tree))
    alone = MCTS(VisualFakeEnv(max_steps=6), DescribingPolicy(), CFG).search(TASK)
    assert [tree.decisions() for tree in trees] == [alone.decisions()] * 2
    assert [n.note for n in trees[0].nodes] == [n.note for n in alone.nodes]


def test_evaluation_keeps_frames_and_notes() -> None:
    policy = DescribingPolicy()
    episode = play(VisualFakeEnv(max_steps=6), policy, TASK, max_steps=6)
    assert episode.notes is not None and len(episode.notes) == episode.steps
    assert [s.depth for s in policy.described] == list(range(episode.steps))
    assert "notes" in episode.to_json()
    text = play(VisualFakeEnv(max_steps=6), FakePolicy(), TASK, max_steps=6)
    assert text.notes is None and "notes" not in text.to_json()
    assert text.actions == episode.actions
