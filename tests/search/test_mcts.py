"""Search logic on a fake deterministic world with a scripted policy (see fakes.py)."""

from __future__ import annotations

import json
import math

import pytest

from mctsep.config import SearchConfig, search_preset
from mctsep.search.extract import (
    b_trajectories,
    greedy_path,
    preference_pairs,
    success_trajectories,
)
from mctsep.search.mcts import MCTS, backup, best_move, puct_score, select_child
from mctsep.search.tree import ROOT, Node, Rollout, Tree
from tests.search.fakes import TASK, FakeEnv, FakePolicy

GOOD = {"go a": 3.0, "take key": 3.0, "open door": 3.0}
MISLEADING = {"go b": 2.0, "go a": 1.5, "take key": 3.0, "open door": 3.0}


def small_tree(priors: list[float]) -> Tree:
    tree = Tree.new(TASK, "start", ["x", "y", "z"][: len(priors)])
    for action, p in zip(["x", "y", "z"], priors, strict=False):
        tree.add_child(ROOT, action, p)
    return tree


# --- pure parts ----------------------------------------------------------------------------


def test_puct_score_paper_and_alphazero_forms() -> None:
    child = Node(parent=0, action="a", depth=1, prior=0.5, visits=3, q=0.2)
    assert puct_score(child, 8, 2.0, "paper") == pytest.approx(0.2 + 2 * 0.5 * math.sqrt(8 / 4))
    assert puct_score(child, 8, 2.0, "alphazero") == pytest.approx(0.2 + 2 * 0.5 * math.sqrt(8) / 4)


def test_select_child_prefers_prior_when_unvisited_and_value_once_visited() -> None:
    tree = small_tree([0.2, 0.5, 0.3])
    tree.nodes[ROOT].visits = 1
    assert tree.nodes[select_child(tree, ROOT, 1.0, "paper")].action == "y"
    x = tree.nodes[1]
    x.visits, x.q = 1, 0.9
    tree.nodes[ROOT].visits = 2
    # x: 0.9 + 0.2 * sqrt(2/2) = 1.1 beats y: 0.5 * sqrt(2) = 0.707
    assert tree.nodes[select_child(tree, ROOT, 1.0, "paper")].action == "x"


def test_select_child_ties_go_to_the_first_child() -> None:
    tree = small_tree([0.4, 0.4, 0.2])  # N(s) = 0: every score is Q = 0
    assert select_child(tree, ROOT, 1.0, "paper") == 1


def test_backup_matches_hand_computed_values() -> None:
    tree = Tree.new(TASK, "start", ["a"])
    a = tree.add_child(ROOT, "a", 1.0)
    b = tree.add_child(a, "b", 1.0)
    backup(tree, [ROOT, a, b], 1.0, 0.9)
    backup(tree, [ROOT, a], 0.5, 0.9)
    # b saw one return of 1; a saw 0.9 (discounted from b) and 0.5; the root 0.81 and 0.45.
    assert (tree.nodes[b].visits, tree.nodes[b].value_sum, tree.nodes[b].q) == (1, 1.0, 1.0)
    assert tree.nodes[a].visits == 2
    assert tree.nodes[a].value_sum == pytest.approx(1.4)
    assert tree.nodes[a].q == pytest.approx(0.7)
    assert tree.nodes[ROOT].value_sum == pytest.approx(0.81 + 0.45)
    for node in tree.nodes:  # the incremental Q update is the mean of the returns
        assert node.q == pytest.approx(node.value_sum / node.visits)


def test_best_move_is_most_visited_then_highest_q() -> None:
    tree = small_tree([0.1, 0.6, 0.3])
    for i, (n, q) in zip((1, 2, 3), [(2, 0.9), (2, 0.3), (1, 1.0)], strict=True):
        tree.nodes[i].visits, tree.nodes[i].q = n, q
    assert best_move(tree, ROOT) == 1


# --- whole searches --------------------------------------------------------------------------


def run(weights: dict[str, float], **cfg) -> tuple[Tree, FakeEnv, FakePolicy]:
    env, policy = FakeEnv(), FakePolicy(weights)
    tree = MCTS(env, policy, SearchConfig(**cfg)).search(TASK)
    return tree, env, policy


def test_search_recovers_from_a_misleading_prior() -> None:
    tree, env, _ = run(MISLEADING, exclude_actions=())
    root_children = {tree.nodes[c].action: tree.nodes[c] for c in tree.nodes[ROOT].children}
    assert root_children["go a"].q > root_children["go b"].q == 0.0
    assert tree.stats["won"] == 1.0
    assert [tree.nodes[m].action for m in tree.moves[1:]] == ["go a", "take key", "open door"]
    assert env.resets == 1  # one reset per task; every other move is a restore


def test_success_found_inside_a_simulation_is_in_b() -> None:
    tree, _, _ = run(GOOD, simulations=1, max_moves=1)  # one move: the win is only a rollout
    trajectories = success_trajectories(tree)
    assert [t.actions for t in trajectories] == [("go a", "take key", "open door")]
    assert trajectories[0].source == "rollout"
    assert len(trajectories[0].candidates) == 3
    assert trajectories[0].state.history[-1] == ("open door", "You are in won.")


def test_b_holds_every_distinct_winning_path_once() -> None:
    tree, _, _ = run(MISLEADING, exclude_actions=())
    paths = [t.actions for t in success_trajectories(tree)]
    assert ("go a", "take key", "open door") in paths
    assert len(paths) == len(set(paths))
    for path in paths:  # each one really wins when replayed on a fresh world
        env = FakeEnv()
        env.reset(TASK)
        assert [env.step(a).won for a in path][-1]


def test_beyond_greedy_b_leaves_out_only_the_path_greedy_play_already_wins() -> None:
    good, _, _ = run(GOOD, simulations=1, max_moves=1)  # greedy play wins from the start
    assert greedy_path(good) == ("go a", "take key", "open door")
    assert b_trajectories(good, "all") == success_trajectories(good)
    assert b_trajectories(good, "beyond_greedy") == []
    misled, _, _ = run(MISLEADING, exclude_actions=())  # greedy play walks into the pit
    assert greedy_path(misled) == ("go b",)
    found = success_trajectories(misled)
    assert found and b_trajectories(misled, "beyond_greedy") == found
    with pytest.raises(ValueError, match="all, beyond_greedy"):
        b_trajectories(good, "novel")


def test_greedy_play_is_unknown_where_the_top_prior_child_was_never_visited() -> None:
    tree = small_tree([0.2, 0.7, 0.1])
    assert greedy_path(tree) is None
    assert greedy_path(Tree.new(TASK, "start", [])) is None


def test_p_prefers_the_path_to_the_key_at_the_root() -> None:
    tree, _, _ = run(MISLEADING, exclude_actions=())
    pairs = preference_pairs(tree)
    at_root = {(p.chosen, p.rejected) for p in pairs if p.node == ROOT}
    assert ("go a", "go b") in at_root
    for p in pairs:
        assert p.chosen != p.rejected and p.q_chosen > p.q_rejected
        assert p.n_chosen > 0 and p.n_rejected > 0
    assert preference_pairs(tree, margin=10.0) == []


def test_min_visits_drops_pairs_with_a_child_tried_too_rarely() -> None:
    tree, _, _ = run(MISLEADING, exclude_actions=(), simulations=12, prior_temperature=10.0)
    pairs = preference_pairs(tree)
    often = preference_pairs(tree, min_visits=2)
    assert often and len(often) < len(pairs)
    assert often == [p for p in pairs if min(p.n_chosen, p.n_rejected) >= 2]


def test_critic_below_threshold_only_expands_move_roots() -> None:
    env, policy = FakeEnv(), FakePolicy(MISLEADING, critic_value=0.1)
    tree = MCTS(env, policy, SearchConfig(exclude_actions=())).search(TASK)
    move_roots = set(tree.moves)
    for index, node in enumerate(tree.nodes):
        if node.expanded and not node.terminal:
            assert index in move_roots, f"node {index} expanded without passing the critic"
    asked = [s.actions for s in policy.critic_states]
    assert len(asked) == len(set(asked))  # the critic is asked once per state


def test_critic_gate_decides_whether_a_leaf_below_the_move_root_grows() -> None:
    def hall_after_one_move(**cfg) -> Node:
        env, policy = FakeEnv(), FakePolicy(MISLEADING, critic_value=cfg.pop("critic"))
        tree = MCTS(env, policy, SearchConfig(max_moves=1, exclude_actions=(), **cfg)).search(TASK)
        return next(n for n in tree.nodes if n.action == "go a")

    assert hall_after_one_move(critic=0.9).children  # 0.9 > tau: expanded in simulation 3
    assert not hall_after_one_move(critic=0.1).children  # 0.1 < tau: simulated, not expanded
    assert hall_after_one_move(critic=0.1, use_critic=False).children  # gate off


def test_nothing_happens_and_terminal_losses_are_handled() -> None:
    tree, _, _ = run({"look": 5.0, "go b": 4.0, "go a": 1.0}, exclude_actions=())
    by_action = {tree.nodes[c].action: tree.nodes[c] for c in tree.nodes[ROOT].children}
    assert by_action["look"].observation == "Nothing happens."
    assert by_action["go b"].terminal and not by_action["go b"].won
    assert by_action["go b"].expanded is False and not by_action["go b"].children


def test_skip_idle_keeps_self_loops_out_of_the_tree_and_its_rollouts() -> None:
    # A policy that copies its last "look" spends every rollout on it and never wins; told
    # which actions go nowhere, the search offers the next best and finds the door.
    weights = {"look": 9.0, **GOOD}
    looped, _, _ = run(weights, exclude_actions=(), width=1, max_moves=3)
    skipped, _, _ = run(weights, exclude_actions=(), width=1, max_moves=3, skip_idle=True)

    def actions(tree: Tree) -> set[str]:
        seen = {n.action for n in tree.nodes if n.action is not None}
        return seen | {a for n in tree.nodes for r in n.rollouts for a in r.actions}

    assert "look" in actions(looped) and looped.stats["won"] == 0.0
    assert "look" not in actions(skipped) and skipped.stats["won"] == 1.0
    assert all("look" not in n.candidates for n in skipped.nodes)
    assert all("look" not in c for n in skipped.nodes for r in n.rollouts for c in r.candidates)


def test_width_limits_children_and_renormalises_priors() -> None:
    tree, _, _ = run(MISLEADING, width=2, exclude_actions=())
    for node in tree.nodes:
        assert len(node.children) <= 2
        if node.children:
            assert sum(tree.nodes[c].prior for c in node.children) == pytest.approx(1.0)


def test_prior_temperature_lets_a_confident_prior_branch() -> None:
    # The prior bets on the pit; every simulation into it fails, so Q is 0 there and only the
    # prior ratio decides whether PUCT ever tries a sibling.
    confident = {"go b": 20.0, "take key": 3.0, "open door": 3.0}
    plain, _, _ = run(confident, simulations=3, max_moves=1)
    assert [plain.nodes[c].visits for c in plain.nodes[ROOT].children] == [3, 0, 0]
    assert preference_pairs(plain) == []

    flat, _, _ = run(confident, simulations=3, max_moves=1, prior_temperature=10.0)
    children = [flat.nodes[c] for c in flat.nodes[ROOT].children]
    assert [c.action for c in children][0] == "go b"  # the order of the prior is kept
    assert sum(c.prior for c in children) == pytest.approx(1.0)
    assert children[0].prior < 0.5 < 0.9 < plain.nodes[plain.nodes[ROOT].children[0]].prior
    pairs = {(p.chosen, p.rejected) for p in preference_pairs(flat) if p.node == ROOT}
    assert ("go a", "go b") in pairs


def test_the_raw_prior_keeps_the_unexpanded_mass_out() -> None:
    weights = {"go a": 1.0, "go b": 2.0, "look": 1.0}  # pi: 0.25, 0.5, 0.25
    kept, _, _ = run(weights, exclude_actions=(), width=2, max_moves=1)
    raw, _, _ = run(weights, exclude_actions=(), width=2, max_moves=1,
                    renormalise_prior=False)
    priors = [raw.nodes[c].prior for c in raw.nodes[ROOT].children]
    assert priors == pytest.approx([0.5, 0.25])  # pi(a|s) itself at temperature 1
    assert sum(kept.nodes[c].prior for c in kept.nodes[ROOT].children) == pytest.approx(1.0)


def test_excluded_actions_never_appear() -> None:
    tree, _, _ = run(MISLEADING, exclude_actions=("look",))
    assert all(n.action != "look" for n in tree.nodes)


def test_sampled_expansion_is_deterministic_per_seed() -> None:
    a, _, _ = run(MISLEADING, expansion="sample", width=2, seed=3)
    b, _, _ = run(MISLEADING, expansion="sample", width=2, seed=3)
    assert json.dumps(a.to_json()["nodes"]) == json.dumps(b.to_json()["nodes"])


def test_rollouts_are_reused_not_rerun() -> None:
    env, policy = FakeEnv(), FakePolicy(MISLEADING, critic_value=0.0)
    tree = MCTS(env, policy, SearchConfig(simulations=6, max_moves=1)).search(TASK)
    for node in tree.nodes:
        budgets = [len(r.actions) for r in node.rollouts]
        assert len(budgets) == len(set(budgets))


def test_tree_round_trips_through_json(tmp_path) -> None:
    tree, _, _ = run(MISLEADING, exclude_actions=())
    path = tmp_path / "t" / "tree.json"
    tree.save(path)
    again = Tree.load(path)
    assert again.to_json() == json.loads(path.read_text())
    assert again.task == TASK and len(again.nodes) == len(tree.nodes)
    assert [p.chosen for p in preference_pairs(again)] == [p.chosen for p in preference_pairs(tree)]
    assert not list(path.parent.glob(".*tmp"))


def test_paper_preset_is_named() -> None:
    cfg = search_preset("paper")
    assert (cfg.max_depth, cfg.width, cfg.simulations) == (10, 3, 3)


def test_rollout_record_keeps_candidates() -> None:
    r = Rollout(["a"], ["o"], [["a", "b"]], 1.0, True, True)
    assert r.candidates == [["a", "b"]]
