"""The search tree as plain data: a flat list of slotted nodes addressed by index.

Flat and index-addressed (as in DeepMind's mctx) so that a tree serialises to JSON and back
without pointer chasing, can be saved mid-run, inspected, drawn, and mined for B and P. The
environment snapshot of a node lives beside the tree (``Tree.snapshots``), never in the JSON.

A visual environment's frames live beside the tree too (``Tree.frames``, by node: the frame of
the node's observation), so a tree's states carry them while the search runs and after; a
describing policy's notes (``State.notes``) are on the nodes (``Node.note``: the text written
with the node's action) and in the JSON. Fields a text search never sets (a node's note, a
rollout's notes) are left out of the JSON while unset, so text trees are what they were.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mctsep.core.atomic import write_json
from mctsep.core.files import DataError, read_json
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
    frames: dict[int, Any] = field(default_factory=dict, repr=False)  # node -> its frame

    @classmethod
    def new(
        cls, task: Task, first_observation: str, candidates: list[str], frame: Any = None
    ) -> Tree:
        root = Node(parent=None, action=None, depth=0, observation=first_observation)
        root.candidates = candidates
        tree = cls(task=task, goal=task.goal, nodes=[root], moves=[ROOT])
        if frame is not None:
            tree.frames[ROOT] = frame
        return tree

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
        frames = [self.frames.get(i) for i in path] if self.frames else []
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
        layout or batch differ in their last digits, and only what they decided is compared."""
        nodes = [_node_json(n) for n in self.nodes]
        for node in nodes:
            node.pop("prior")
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

    def save(self, path: Path) -> None:
        write_json(path, self.to_json())

    @classmethod
    def load(cls, path: Path) -> Tree:
        """A saved tree; a damaged file (a truncated copy, an edit) is a one-line DataError."""
        fix = "delete it and search the task again (its search resumes), or restore a copy"
        data = read_json(path, dict, fix)
        try:
            return cls.from_json(data)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise DataError(f"{path} is not a search tree mctsep wrote ({type(exc).__name__}: "
                            f"{exc}): {fix}") from exc


def _unless_all_none(values: list[Any]) -> tuple[Any, ...]:
    """``State``'s convention: no notes (frames) at all is the empty tuple."""
    return tuple(values) if any(v is not None for v in values) else ()


# Written only when set: a text search's trees stay byte for byte what they were.
_UNSET_LEFT_OUT = ("note", "notes")


def _unset_left_out(data: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in data.items() if not (k in _UNSET_LEFT_OUT and v is None)}


def _node_json(node: Node) -> dict[str, Any]:
    nested = ("rollouts", "estimates")
    out = {name: getattr(node, name) for name in Node.__slots__ if name not in nested}
    out["rollouts"] = [_unset_left_out(asdict(r)) for r in node.rollouts]
    out["estimates"] = [asdict(e) for e in node.estimates]
    return _unset_left_out(out)

