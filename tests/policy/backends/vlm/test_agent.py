"""The tiny Qwen2-VL as the agent on BabyAI's visual mode: a search (search.mcts) whose states
carry the frames and the notes the model wrote, and an evaluation episode (evaluate.play)."""

from __future__ import annotations

import json

import pytest

from mctsep.config import SearchConfig
from mctsep.envs.babyai import BabyAITasks
from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.envs.babyai.levels import LEVELS
from mctsep.evaluate.play import evaluate
from mctsep.search.mcts import MCTS
from mctsep.search.tree import Tree

CFG = SearchConfig(simulations=2, max_depth=2, width=2, max_moves=2, seed=0)


@pytest.fixture(scope="module")
def task():
    return BabyAITasks().task(LEVELS[0], 2_000_000_000)


def test_a_search_on_babyai_visual_keeps_frames_and_notes(make_vlm, task) -> None:
    policy = make_vlm()
    env = BabyAIEnv(max_steps=8, mode="visual")
    tree = MCTS(env, policy, CFG).search(task)
    visited = [i for i, n in enumerate(tree.nodes) if n.visited]
    assert len(visited) >= 3 and len(tree.moves) > 1
    for index in visited:
        state = tree.state(index)
        assert len(state.frames) == state.depth + 1
        assert all(f is not None and f.shape == (224, 224, 3) for f in state.frames)
        assert len(state.notes) == state.depth
        assert all(isinstance(n, str) for n in state.notes)
        for i in range(state.depth):  # the note with action i is the model's on the state before
            assert state.notes[i] == policy.describe(state.upto(i))
    deepest = max(visited, key=lambda i: tree.nodes[i].depth)
    assert policy.renderer.prompt(tree.state(deepest)).images[0].image.digest  # one image
    assert len(policy.renderer.prompt(tree.state(deepest)).images) == 1
    assert policy.stats.describe_calls >= 1 and policy.stats.memo_hits > 0
    again = Tree.from_json(json.loads(json.dumps(tree.to_json())))
    assert [n.note for n in again.nodes] == [n.note for n in tree.nodes]


def test_an_evaluation_episode_on_babyai_visual(make_vlm, task, tmp_path) -> None:
    policy = make_vlm()
    env = BabyAIEnv(max_steps=3, mode="visual")
    report = evaluate([task], env, policy, tmp_path, max_steps=3)
    assert report["meta"]["dtype"] == "float32" and report["overall"]
    episode = json.loads(next((tmp_path / "episodes").glob("*.json")).read_text())
    assert episode["steps"] == 3 and len(episode["notes"]) == 3
    assert all(a in ("turn left", "turn right", "go forward", "pick up", "drop", "toggle")
               for a in episode["actions"])
    assert policy.stats.describe_calls == 3
