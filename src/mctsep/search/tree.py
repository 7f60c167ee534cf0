"""The search tree as plain data: a flat list of slotted nodes addressed by index.

Flat and index-addressed (as in DeepMind's mctx) so that a tree serialises to JSON and back
without pointer chasing, can be saved mid-run, inspected, drawn, and mined for B and P. The
environment snapshot of a node lives beside the tree (``Tree.snapshots``), never in the JSON.

A visual environment's frames are named by content (``core.frames.frame_sha``): a node holds
the name of its observation's frame (``Node.frame``), a rollout those of the observations it
saw (``Rollout.frames``), and the tree the pixels of every frame its search produced
(``Tree.images``, by name), so a tree's states carry their frames while the search runs and
after. ``Tree.save`` writes each frame once as ``<frames folder>/<sha>.png`` (default: a
``frames`` folder beside the tree file; the collection passes ``<out>/frames``, beside
``trees/``) and records that folder in the JSON relative to the tree file (``"frames"``), so a
tree on disk keeps its frames: ``Tree.load`` reads them back from there on demand, and the
report shows them. A describing policy's notes (``State.notes``) are on the nodes
(``Node.note``: the text written with the node's action) and in the JSON. Fields a text search
never sets (a node's note and frame, a rollout's notes and frames) are left out of the JSON
while unset, so text trees are what they were.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mctsep.core.atomic import write_json
from mctsep.core.files import DataError, read_json
from mctsep.core.frames import FrameStore, frame_sha
from mctsep.core.state import State
from mctsep.envs.base import Snapshot, Task

ROOT = 0


@dataclass(slots=True)
class Rollout:
    """A greedy simulation from a node: what it did, what the engine said, what it earned."""

    actions: list[str]
    observations: list[str]
    candidates: list[list[str]]  # admissible actions before each of ``actions`` (for prompts)
    reward: float  # r_o of the final state
    won: bool
    done: bool  # ended in a terminal state (won, or the episode's step cap), not at the horizon
    horizon: int | None = None  # the step budget it was given (None: trees before 2026-12-17)
    notes: list[str | None] | None = None  # a describing policy's note with each action
    frames: list[str | None] | None = None  # the frame (its sha) of each observation


@dataclass(slots=True)
class Estimate:
    """What the simulations that reached a node under one horizon found.

    ``horizon`` is the absolute depth at which those simulations stopped (the move root's depth
    plus ``max_depth``): two siblings' estimates are comparable only under a common horizon, since
    a deeper horizon can find a win a shallower one cannot. ``outcome_sum`` adds the undiscounted
    outcome rewards r_o (1 won, 0.5 partial, 0 nothing), ``return_sum`` the discounted returns.
    """

    horizon: int
    visits: int = 0
    outcome_sum: float = 0.0
    return_sum: float = 0.0

    @property
    def outcome(self) -> float:
        return self.outcome_sum / self.visits if self.visits else 0.0

    @property
    def value(self) -> float:
        return self.return_sum / self.visits if self.visits else 0.0


@dataclass(slots=True)
class Node:
    parent: int | None
    action: str | None  # the edge from the parent; None at the root
    depth: int
    prior: float = 1.0  # pi(a | parent state), tempered (search.renormalise_prior)
    observation: str | None = None  # None until the edge is first traversed
    candidates: list[str] = field(default_factory=list)  # admissible actions in this state
    children: list[int] = field(default_factory=list)
    visits: int = 0  # N(s) == N(parent, a)
    value_sum: float = 0.0  # V(s): sum of discounted returns backed up through s
    q: float = 0.0  # Q(parent, a): running mean of the child's returns
    critic: float | None = None
    expanded: bool = False
    terminal: bool = False
    won: bool = False
    progress: float = 0.0
    rollouts: list[Rollout] = field(default_factory=list)
    estimates: list[Estimate] = field(default_factory=list)  # per horizon (search.extract)
    # a describing policy's "what_you_see" written with ``action`` (about the parent's frame)
    note: str | None = None
    frame: str | None = None  # the sha of the frame of ``observation`` (visual environments)

    @property
    def visited(self) -> bool:
        return self.observation is not None

    def estimate(self, horizon: int) -> Estimate:
        """This node's estimate under ``horizon``, created empty the first time."""
        for found in self.estimates:
            if found.horizon == horizon:
                return found
        self.estimates.append(Estimate(horizon))
        return self.estimates[-1]


@dataclass
class Tree:
    task: Task
    goal: str
    nodes: list[Node]
    moves: list[int] = field(default_factory=list)  # the roots of successive moves
    stats: dict[str, float] = field(default_factory=dict)
    snapshots: dict[int, Snapshot] = field(default_factory=dict, repr=False)
    images: dict[str, Any] = field(default_factory=dict, repr=False)  # sha -> pixels
    store: FrameStore | None = field(default=None, repr=False)  # where a loaded tree's lie

    @classmethod
    def new(
        cls, task: Task, first_observation: str, candidates: list[str], frame: Any = None
    ) -> Tree:
        root = Node(parent=None, action=None, depth=0, observation=first_observation)
        root.candidates = candidates
        tree = cls(task=task, goal=task.goal, nodes=[root], moves=[ROOT])
        root.frame = tree.keep_frame(frame)
        return tree

    def keep_frame(self, frame: Any) -> str | None:
        """Hold ``frame``'s pixels and return its name (None for no frame)."""
        if frame is None:
            return None
        sha = frame_sha(frame)
        self.images.setdefault(sha, frame)
        return sha

    def frame(self, sha: str | None) -> Any:
        """The pixels of frame ``sha``: held, or read from the folder the tree was loaded
        with; None for no frame. A frame in neither is a DataError."""
        if sha is None:
            return None
        found = self.images.get(sha)
        if found is not None:
            return found
        if self.store is not None:
            try:
                return self.store.get(sha)
            except OSError as exc:
                raise DataError(f"frame {sha} of the tree of {self.task.id} is missing from "
                                f"{self.store.folder} ({exc.__class__.__name__}): copy the "
                                "frames folder with the trees, or search the task again") from exc
        raise DataError(f"the tree of {self.task.id} names frame {sha} but holds no frames: "
                        "load it with Tree.load from its file")

    def add_child(self, parent: int, action: str, prior: float) -> int:
        node = Node(parent=parent, action=action, depth=self.nodes[parent].depth + 1, prior=prior)
        self.nodes.append(node)
        index = len(self.nodes) - 1
        self.nodes[parent].children.append(index)
        return index

    def path(self, index: int) -> list[int]:
        """Node indices from the root to ``index``, inclusive."""
        out = []
        current: int | None = index
        while current is not None:
            out.append(current)
            current = self.nodes[current].parent
        return out[::-1]

    def state(self, index: int) -> State:
        """s_t of a visited node: the goal, the first observation, the (action, obs) pairs,
        and where the search recorded them, the frames and notes."""
        path = self.path(index)
        steps, notes = [], []
        for i in path[1:]:
            node = self.nodes[i]
            assert node.action is not None and node.observation is not None
            steps.append((node.action, node.observation))
            notes.append(node.note)
        frames = [self.frame(self.nodes[i].frame) for i in path]
        return State(self.goal, self.nodes[ROOT].observation or "", tuple(steps),
                     _unless_all_none(notes), _unless_all_none(frames))

    def actions(self, index: int) -> list[str]:
        return [self.nodes[i].action or "" for i in self.path(index)[1:]]

    # -- persistence -----------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        return {
            "task": asdict(self.task),
            "goal": self.goal,
            "moves": self.moves,
            "stats": self.stats,
            "nodes": [_node_json(n) for n in self.nodes],
        }

    def decisions(self) -> str:
        """What the search decided, comparable across runs: the nodes (shape, actions, visits,
        values, rollouts), whether the critic was asked, and the moves; the model's answers
        themselves (priors, critic values) are left out, since float32 forwards of another
        layout or batch differ in their last digits, and only what they decided is compared;
        frames too, which the environment showed rather than the search decided."""
        nodes = [_node_json(n) for n in self.nodes]
        for node in nodes:
            node.pop("prior")
            node.pop("frame", None)
            for rollout in node["rollouts"]:
                rollout.pop("frames", None)
            node["critic"] = node["critic"] is not None
        return json.dumps({"nodes": nodes, "moves": self.moves}, sort_keys=True)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Tree:
        nodes = []
        for raw in data["nodes"]:
            raw = dict(raw)
            raw["rollouts"] = [Rollout(**r) for r in raw.get("rollouts", [])]
            raw["estimates"] = [Estimate(**e) for e in raw.get("estimates", [])]
            nodes.append(Node(**raw))
        return cls(
            task=Task(**data["task"]),
            goal=data["goal"],
            nodes=nodes,
            moves=list(data.get("moves", [ROOT])),
            stats=dict(data.get("stats", {})),
        )

    def frame_names(self) -> list[str]:
        """Every frame the tree names (nodes and rollouts), each once, in first-seen order."""
        names = [n.frame for n in self.nodes]
        names += [sha for n in self.nodes for r in n.rollouts for sha in (r.frames or ())]
        return list(dict.fromkeys(sha for sha in names if sha is not None))

    def save(self, path: Path, frames: Path | None = None) -> None:
        """Write the tree to ``path`` and, where it names frames, each frame it holds to the
        folder ``frames`` (default: ``frames/`` beside ``path``) as ``<sha>.png``; the JSON
        records that folder relative to itself. The frames go first, so a tree on disk never
        names a frame that is not there."""
        data = self.to_json()
        names = self.frame_names()
        if names:
            folder = Path(frames) if frames is not None else Path(path).parent / "frames"
            store = FrameStore(folder)
            for sha in names:
                if sha in self.images:
                    store.put(self.images[sha], sha)
            data["frames"] = Path(os.path.relpath(folder, Path(path).parent)).as_posix()
        write_json(path, data)

    @classmethod
    def load(cls, path: Path) -> Tree:
        """A saved tree, its frames read on demand from the folder its JSON names; a damaged
        file (a truncated copy, an edit) is a one-line DataError."""
        fix = "delete it and search the task again (its search resumes), or restore a copy"
        data = read_json(path, dict, fix)
        try:
            tree = cls.from_json(data)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise DataError(f"{path} is not a search tree mctsep wrote ({type(exc).__name__}: "
                            f"{exc}): {fix}") from exc
        folder = frames_folder(Path(path), data)
        if folder is not None:
            tree.store = FrameStore(folder)
        return tree


def frames_folder(path: Path, data: dict[str, Any]) -> Path | None:
    """The frames folder a tree file at ``path`` (its JSON ``data``) names, or None."""
    relative = data.get("frames")
    return Path(path).parent / relative if isinstance(relative, str) and relative else None


def _unless_all_none(values: list[Any]) -> tuple[Any, ...]:
    """``State``'s convention: no notes (frames) at all is the empty tuple."""
    return tuple(values) if any(v is not None for v in values) else ()


# Written only when set: a text search's trees stay byte for byte what they were.
_UNSET_LEFT_OUT = ("note", "notes", "frame", "frames")


def _unset_left_out(data: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in data.items() if not (k in _UNSET_LEFT_OUT and v is None)}


def _node_json(node: Node) -> dict[str, Any]:
    nested = ("rollouts", "estimates")
    out = {name: getattr(node, name) for name in Node.__slots__ if name not in nested}
    out["rollouts"] = [_unset_left_out(asdict(r)) for r in node.rollouts]
    out["estimates"] = [asdict(e) for e in node.estimates]
    return _unset_left_out(out)

