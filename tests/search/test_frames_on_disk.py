"""A visual search's frames on disk: PNG files named by content beside the trees, referenced
from the tree JSON (nodes and rollouts), read back by ``Tree.load``, and sent with a Ray
worker's tree. A text tree names none and writes no folder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mctsep.collect.writer import collect, frames_dir
from mctsep.core.files import DataError
from mctsep.core.frames import frame_sha
from mctsep.search.extract import success_trajectories
from mctsep.search.mcts import MCTS
from mctsep.search.tree import Tree
from tests.search.fakes import TASK, FakeEnv, FakePolicy
from tests.search.test_notes import CFG, DescribingPolicy, VisualFakeEnv, frame_of


def _visual_tree() -> Tree:
    return MCTS(VisualFakeEnv(max_steps=6), DescribingPolicy(), CFG).search(TASK)


def test_nodes_and_rollouts_name_their_frames_and_the_tree_holds_them() -> None:
    tree = _visual_tree()
    visited = [n for n in tree.nodes if n.visited]
    assert all(n.frame == frame_sha(frame_of(n.observation or "")) for n in visited)
    rollouts = [r for n in tree.nodes for r in n.rollouts if r.actions]
    assert rollouts and all(r.frames == [frame_sha(frame_of(o)) for o in r.observations]
                            for r in rollouts)
    assert set(tree.frame_names()) == set(tree.images)
    data = tree.to_json()
    assert all("frame" in n for n in data["nodes"] if n["observation"] is not None)


def test_a_saved_tree_keeps_its_frames(tmp_path) -> None:
    tree = _visual_tree()
    path = tmp_path / "search" / "trees" / "door.json"
    tree.save(path, tmp_path / "search" / "frames")
    data = json.loads(path.read_text())
    assert data["frames"] == "../frames"  # relative to the tree file
    written = sorted(p.stem for p in (tmp_path / "search" / "frames").glob("*.png"))
    assert written == sorted(tree.frame_names())
    again = Tree.load(path)
    assert again.images == {} and again.store is not None
    for index, node in enumerate(tree.nodes):
        if node.visited:
            a, b = tree.state(index), again.state(index)
            assert a == b and len(a.frames) == len(b.frames)
            assert all(np.array_equal(x, y) for x, y in zip(a.frames, b.frames, strict=True))
    # B from the loaded tree: rollout states carry their frames too
    for old, new in zip(success_trajectories(tree), success_trajectories(again), strict=True):
        assert [frame_sha(f) for f in old.state.frames] == [frame_sha(f) for f in new.state.frames]
    # the default folder is beside the file
    tree.save(tmp_path / "alone.json")
    assert json.loads((tmp_path / "alone.json").read_text())["frames"] == "frames"
    # a frame gone from disk is a one-line error naming it
    next((tmp_path / "search" / "frames").glob("*.png")).unlink()
    with pytest.raises(DataError, match="is missing from"):
        [Tree.load(path).state(i) for i, n in enumerate(tree.nodes) if n.visited]


def test_a_text_tree_writes_no_frames(tmp_path) -> None:
    tree = MCTS(FakeEnv(max_steps=6), FakePolicy(), CFG).search(TASK)
    tree.save(tmp_path / "t.json")
    assert "frames" not in json.loads((tmp_path / "t.json").read_text())
    assert not (tmp_path / "frames").exists()
    assert all("frame" not in n for n in tree.to_json()["nodes"])


class _Searcher:
    """A collection searcher that hands over trees the way the Ray pool does: rebuilt from
    their JSON, with the frames' pixels beside it (``ray_pool.SearchWorker.run``)."""

    def run(self, tasks, deliver):
        for task in tasks:
            tree = _visual_tree()
            moved = Tree.from_json(json.loads(json.dumps(tree.to_json())))
            moved.images = tree.images
            deliver(task, moved, 1)
        return []


def test_a_collection_writes_the_frames_beside_the_trees(tmp_path) -> None:
    from mctsep.config import PolicyConfig

    collect(_Searcher(), [TASK], CFG, PolicyConfig(), tmp_path)
    tree = Tree.load(tmp_path / "trees" / "fake__door.json")
    assert frames_dir(tmp_path) == tmp_path / "frames"
    assert {p.stem for p in frames_dir(tmp_path).glob("*.png")} == set(tree.frame_names())
