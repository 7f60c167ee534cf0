"""P from comparable estimates (issue #16): horizons recorded, outcome class first, discounting
only as a tie-break, no pair across horizons; the paper's Q rule kept beside it."""

from __future__ import annotations

import pytest

from mctsep.config import SearchConfig
from mctsep.search.extract import preference_pairs
from mctsep.search.mcts import MCTS, backup
from mctsep.search.tree import ROOT, Estimate, Tree
from tests.search.fakes import TASK, FakeEnv, FakePolicy

MISLEADING = {"go b": 2.0, "go a": 1.5, "take key": 3.0, "open door": 3.0}


def siblings(*estimates: list[Estimate]) -> Tree:
    """A root whose children a, b, c, ... hold the given estimates (q: their first value)."""
    tree = Tree.new(TASK, "start", [])
    for name, found in zip("abcdef", estimates, strict=False):
        child = tree.nodes[tree.add_child(ROOT, name, 0.2)]
        child.observation = f"in {name}"
        child.estimates = found
        child.visits = sum(e.visits for e in found)
        child.q = found[0].value if found else 0.0
    return tree


def est(horizon: int, outcome: float, value: float, visits: int = 1) -> Estimate:
    return Estimate(horizon, visits, outcome * visits, value * visits)


def pairs(tree: Tree, rule: str = "comparable", margin: float = 0.0) -> set[tuple[str, str]]:
    return {(p.chosen, p.rejected) for p in preference_pairs(tree, margin, 1, rule)}


def test_outcome_class_orders_before_discounting() -> None:
    # a: partial progress one step away (0.5 * 0.9); b: a win eight steps away (0.9^8 = 0.43)
    tree = siblings([est(9, 0.5, 0.5 * 0.9)], [est(9, 1.0, 0.9**8)])
    assert pairs(tree, "paper") == {("a", "b")}  # by Q the nearer half-reward wins
    assert pairs(tree) == {("b", "a")}  # by outcome class the win does, however far


def test_the_same_outcome_sooner_is_only_a_tie_break() -> None:
    tree = siblings([est(5, 0.5, 0.5 * 0.9)], [est(5, 0.5, 0.5 * 0.9**3)], [est(5, 0.0, 0.0)],
                    [est(5, 0.0, 0.0)])
    found = pairs(tree)
    assert ("a", "b") in found  # same class, a reaches it sooner
    assert {("a", "c"), ("a", "d"), ("b", "c"), ("b", "d")} <= found
    assert ("c", "d") not in found and ("d", "c") not in found  # nothing vs nothing: no pair
    # a margin on the outcome keeps the class pairs and drops the tie-break
    assert pairs(tree, margin=0.25) == {("a", "c"), ("a", "d"), ("b", "c"), ("b", "d")}


def test_no_pair_without_a_common_horizon() -> None:
    # a was estimated deeper (the child moved into): its win is not comparable with b's nothing
    tree = siblings([est(9, 1.0, 0.7)], [est(5, 0.0, 0.0)])
    assert pairs(tree) == set()
    assert pairs(tree, "paper") == {("a", "b")}
    # with a shared horizon, that one decides
    tree = siblings([est(9, 1.0, 0.7), est(5, 0.0, 0.0)], [est(5, 0.5, 0.45)])
    found = preference_pairs(tree, 0.0, 1, "comparable")
    assert [(p.chosen, p.rejected, p.horizon) for p in found] == [("b", "a", 5)]
    assert (found[0].outcome_chosen, found[0].outcome_rejected) == (0.5, 0.0)


def test_the_won_rule_keeps_only_pairs_backed_by_a_win() -> None:
    # a won every simulation, b half of them, c reached partial progress, d nothing
    tree = siblings([est(6, 1.0, 0.8, 2)], [est(6, 0.5, 0.4, 2)], [est(6, 0.5, 0.45)],
                    [est(6, 0.0, 0.0)])
    assert pairs(tree) >= {("a", "b"), ("a", "c"), ("a", "d"), ("b", "d"), ("c", "d"),
                           ("c", "b")}
    assert pairs(tree, "won") == {("a", "b"), ("a", "c"), ("a", "d")}
    # two wins: the sooner one is preferred, as under "comparable"
    tree = siblings([est(6, 1.0, 0.9)], [est(6, 1.0, 0.7)])
    assert pairs(tree, "won") == {("a", "b")}


def test_an_unknown_rule_is_refused() -> None:
    with pytest.raises(ValueError, match="comparable, paper, won"):
        preference_pairs(siblings(), rule="q")


def test_backup_adds_outcomes_and_returns_under_the_horizon() -> None:
    tree = Tree.new(TASK, "start", ["a"])
    a = tree.add_child(ROOT, "a", 1.0)
    backup(tree, [ROOT, a], 0.9 * 0.5, 0.9, outcome=0.5, horizon=4)
    backup(tree, [ROOT, a], 0.0, 0.9, outcome=0.0, horizon=4)
    backup(tree, [ROOT, a], 1.0, 0.9, outcome=1.0, horizon=6)
    by = {e.horizon: e for e in tree.nodes[a].estimates}
    assert (by[4].visits, by[4].outcome, by[4].value) == (2, 0.25, pytest.approx(0.225))
    assert (by[6].visits, by[6].outcome) == (1, 1.0)
    assert tree.nodes[a].visits == 3  # Q and N as before: every backup counts
    assert {e.horizon for e in tree.nodes[ROOT].estimates} == {4, 6}


def test_a_search_records_every_horizon_and_tree_files_keep_them(tmp_path) -> None:
    cfg = SearchConfig(simulations=3, max_depth=4, width=3, max_moves=6, seed=7, gamma=0.9)
    tree = MCTS(FakeEnv(max_steps=6), FakePolicy(MISLEADING, critic_value=0.8), cfg).search(TASK)
    move_depths = {tree.nodes[m].depth for m in tree.moves}
    for node in tree.nodes:
        for rollout in node.rollouts:
            assert rollout.horizon is not None and len(rollout.actions) <= rollout.horizon
            assert node.depth + rollout.horizon - cfg.max_depth in move_depths
        for estimate in node.estimates:  # horizon = a move root's depth + max_depth
            assert estimate.horizon - cfg.max_depth in move_depths
    # the move roots' children were estimated under more than one horizon
    assert any(len(n.estimates) > 1 for n in tree.nodes)
    tree.save(tmp_path / "t.json")
    again = Tree.load(tmp_path / "t.json")
    assert again.nodes[1].estimates == tree.nodes[1].estimates
    assert again.nodes[1].rollouts == tree.nodes[1].rollouts


def test_the_critics_verdicts_are_counted_per_tree() -> None:
    cfg = SearchConfig(simulations=3, max_depth=3, width=3, max_moves=3, gamma=0.9)
    low = MCTS(FakeEnv(max_steps=6), FakePolicy(MISLEADING, critic_value=0.2), cfg).search(TASK)
    assert low.stats["critic_accepted"] == 0 and low.stats["critic_rejected"] > 0
    high = MCTS(FakeEnv(max_steps=6), FakePolicy(MISLEADING, critic_value=0.8), cfg).search(TASK)
    assert high.stats["critic_accepted"] > 0 and high.stats["critic_rejected"] == 0
    asked = sum(n.critic is not None for n in high.nodes)
    assert high.stats["critic_accepted"] + high.stats["critic_rejected"] == asked
