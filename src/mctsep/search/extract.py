"""Mining a finished tree for the paper's two data sets.

B (success trajectories): every distinct action path from the episode's first state that ends
in a won state, whether the win sits in the tree or at the end of a greedy simulation.
P (preference pairs): at every node with two or more visited children, each ordered pair
(a_w, a_l) of children with Q(a_w) > Q(a_l) + margin.

The output is plain data (no prompts): ``train.datasets`` renders it with the policy's prompt
renderer, so search never depends on a model or a chat template.
"""

from __future__ import annotations

from dataclasses import dataclass

from mctsep.core.state import State
from mctsep.envs.base import Task
from mctsep.search.tree import Tree


@dataclass(frozen=True, slots=True)
class Trajectory:
    task: Task
    state: State  # the final state: goal, first observation, every (action, observation)
    candidates: tuple[tuple[str, ...], ...]  # admissible actions before each action
    source: str  # "tree" or "rollout"

    @property
    def actions(self) -> tuple[str, ...]:
        return self.state.actions


@dataclass(frozen=True, slots=True)
class Preference:
    task: Task
    state: State  # s_{t-1}: where the choice is made
    candidates: tuple[str, ...]
    chosen: str
    rejected: str
    q_chosen: float
    q_rejected: float
    n_chosen: int
    n_rejected: int
    node: int


def _tree_steps(tree: Tree, index: int) -> tuple[State, list[tuple[str, ...]]]:
    state = tree.state(index)
    offered = [tuple(tree.nodes[i].candidates) for i in tree.path(index)[:-1]]
    return state, offered


def success_trajectories(tree: Tree) -> list[Trajectory]:
    out: list[Trajectory] = []
    seen: set[tuple[str, ...]] = set()

    def keep(state: State, offered: list[tuple[str, ...]], source: str) -> None:
        if state.actions not in seen:
            seen.add(state.actions)
            out.append(Trajectory(tree.task, state, tuple(offered), source))

    for index, node in enumerate(tree.nodes):
        if not node.visited:
            continue
        if node.won:
            keep(*_tree_steps(tree, index), "tree")
        for rollout in node.rollouts:
            if not rollout.won:
                continue
            state, offered = _tree_steps(tree, index)
            for action, observation in zip(rollout.actions, rollout.observations, strict=True):
                state = state.child(action, observation)
            offered = offered + [tuple(c) for c in rollout.candidates]
            keep(state, offered, "rollout")
    return out


def preference_pairs(tree: Tree, margin: float = 0.0, min_visits: int = 1) -> list[Preference]:
    out: list[Preference] = []
    for index, node in enumerate(tree.nodes):
        visited = [c for c in node.children if tree.nodes[c].visits >= max(min_visits, 1)]
        if len(visited) < 2:
            continue
        state = tree.state(index)
        for w in visited:
            for lo in visited:
                win, lose = tree.nodes[w], tree.nodes[lo]
                if win.q > lose.q + margin:
                    out.append(
                        Preference(
                            task=tree.task,
                            state=state,
                            candidates=tuple(node.candidates),
                            chosen=win.action or "",
                            rejected=lose.action or "",
                            q_chosen=win.q,
                            q_rejected=lose.q,
                            n_chosen=win.visits,
                            n_rejected=lose.visits,
                            node=index,
                        )
                    )
    return out

