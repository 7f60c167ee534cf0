"""Mining a finished tree for the paper's two data sets.

B (success trajectories): every distinct action path from the episode's first state that ends
in a won state, whether the win sits in the tree or at the end of a greedy simulation
(``search.b_rule`` "all", the paper). "beyond_greedy" (ours) leaves out the one path the
policy's own greedy play wins from the start (``greedy_path``): on the reference run 70 of 109
won searches were won by it, so most of B was play the policy already did.
P (preference pairs): at every node with two or more visited children, ordered pairs
(a_w, a_l) of children. Three rules (``search.pair_rule``; docs/algorithm.md has the planner
audit of each on the same trees):

- ``paper`` (default): Q(a_w) > Q(a_l) + margin, the paper's rule as written. Q mixes estimates
  made under different horizons (a child moved into keeps collecting backups under deeper
  horizons while its siblings freeze) and discounting alone (0.5 gamma^3 vs 0.5 gamma^4) orders
  pairs.
- ``comparable``: the two children are compared only under a horizon both were
  estimated under (``tree.Estimate``; the common horizon with the most visits of the rarer
  child), by mean outcome class first (r_o: won 1, partial 0.5, nothing 0) and, when the
  outcomes are equal and not nothing, by the discounted return (the same outcome sooner).
  Children with no common horizon give no pair. Trees saved before estimates were recorded
  have none, so they give no pairs under this rule: mine them with ``paper``.
- ``won``: the ``comparable`` pairs whose chosen child won every simulation under the common
  horizon (mean outcome 1): fewer pairs, but a preference backed by a win, not by the partial
  class (r_o = 0.5), which the planner audit found at chance.

The output is plain data (no prompts): ``train.datasets`` renders it with the policy's prompt
renderer, so search never depends on a model or a chat template.
"""

from __future__ import annotations

from dataclasses import dataclass

from mctsep.core.state import State
from mctsep.envs.base import Task
from mctsep.search.tree import ROOT, Estimate, Node, Tree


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
    # what a describing policy wrote about ``state`` with either action (both children's
    # ``Node.note``: one note per state), for the replies {"what_you_see": note, "action": a}
    note: str | None = None
    horizon: int | None = None  # the common horizon compared (pair_rule "comparable")
    outcome_chosen: float | None = None  # mean r_o under it
    outcome_rejected: float | None = None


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
            notes = rollout.notes or [None] * len(rollout.actions)
            frames = rollout.frames or [None] * len(rollout.actions)
            for action, observation, note, frame in zip(
                    rollout.actions, rollout.observations, notes, frames, strict=True):
                state = state.child(action, observation, tree.frame(frame), note)
            offered = offered + [tuple(c) for c in rollout.candidates]
            keep(state, offered, "rollout")
    return out


B_RULES = ("all", "beyond_greedy")


def greedy_path(tree: Tree) -> tuple[str, ...] | None:
    """What the policy plays alone from the task's start, as the tree recorded it: the root's
    top-prior child, then its first simulation (greedy, so the policy's own choices up to the
    horizon). None where that child was never visited (``expansion: sample`` may not expand
    it, the search may stop first): the tree does not know what greedy play does there."""
    root = tree.nodes[ROOT]
    if not root.children:
        return None
    top = tree.nodes[max(root.children, key=lambda i: tree.nodes[i].prior)]
    if not top.visited or top.action is None:
        return None
    first = tuple(top.rollouts[0].actions) if top.rollouts else ()
    return (top.action, *first)


def b_trajectories(tree: Tree, rule: str = "all",
                   found: list[Trajectory] | None = None) -> list[Trajectory]:
    """B of one tree under ``search.b_rule``: every winning path ("all"), or those the policy's
    greedy play from the start does not already win ("beyond_greedy"). ``found``: the tree's
    ``success_trajectories`` where the caller has them already."""
    if rule not in B_RULES:
        raise ValueError(f"b_rule {rule!r}: choose one of {', '.join(B_RULES)}")
    found = success_trajectories(tree) if found is None else found
    if rule == "all":
        return found
    greedy = greedy_path(tree)
    return [t for t in found if t.actions != greedy]


PAIR_RULES = ("comparable", "paper", "won")
_SAME = 1e-9  # outcome means closer than this are one outcome class


def common_estimates(win: Node, lose: Node) -> tuple[Estimate, Estimate] | None:
    """The two nodes' estimates under the common horizon with the most visits of the rarer."""
    theirs = {e.horizon: e for e in lose.estimates if e.visits}
    shared = [(e, theirs[e.horizon]) for e in win.estimates if e.visits and e.horizon in theirs]
    if not shared:
        return None
    return max(shared, key=lambda pair: (min(pair[0].visits, pair[1].visits), pair[0].horizon))


def comparable_preference(win: Node, lose: Node, margin: float) -> tuple[Estimate, Estimate] | None:
    """The estimates that make ``win`` preferred to ``lose`` under pair_rule "comparable"."""
    found = common_estimates(win, lose)
    if found is None:
        return None
    w, lo = found
    if w.outcome > lo.outcome + margin:
        return found
    same = abs(w.outcome - lo.outcome) < _SAME
    if same and w.outcome > 0 and w.value > lo.value + _SAME + margin * w.outcome:
        return found  # the same outcome, reached sooner
    return None


def preference_pairs(
    tree: Tree, margin: float = 0.0, min_visits: int = 1, rule: str = "comparable"
) -> list[Preference]:
    if rule not in PAIR_RULES:
        raise ValueError(f"pair rule {rule!r}: choose one of {', '.join(PAIR_RULES)}")
    out: list[Preference] = []
    for index, node in enumerate(tree.nodes):
        visited = [c for c in node.children if tree.nodes[c].visits >= max(min_visits, 1)]
        if len(visited) < 2:
            continue
        state = tree.state(index)
        for w in visited:
            for lo in visited:
                win, lose = tree.nodes[w], tree.nodes[lo]
                extra: dict[str, float | int] = {}
                if rule == "paper":
                    if not win.q > lose.q + margin:
                        continue
                else:
                    found = comparable_preference(win, lose, margin)
                    if found is None:
                        continue
                    if rule == "won" and found[0].outcome < 1.0 - _SAME:
                        continue
                    extra = {"horizon": found[0].horizon, "outcome_chosen": found[0].outcome,
                             "outcome_rejected": found[1].outcome}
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
                        note=win.note,
                        **extra,
                    )
                )
    return out

