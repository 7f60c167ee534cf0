"""policy.memo: a remembered answer is the answer a fresh call gives, and the search that uses
it builds the same tree with fewer model calls (fake world, and real generated games with a tiny
HF model in float32)."""

from __future__ import annotations

import json

import pytest

from mctsep.config import PolicyConfig, SearchConfig, search_preset
from mctsep.envs.alfworld import AlfworldEnv
from mctsep.envs.alfworld.generated import GeneratedTasks
from mctsep.policy.backends.hf.policy import HFPolicy
from mctsep.policy.memo import MemoPolicy
from mctsep.search.mcts import MCTS
from tests.policy.helpers import CANDIDATES, states
from tests.search.fakes import TASK, FakeEnv, FakePolicy


def test_hits_answer_as_a_fresh_call_and_are_counted(tiny_model, tiny_tokenizer):
    fresh = HFPolicy(tiny_model, tiny_tokenizer)
    memo = MemoPolicy(HFPolicy(tiny_model, tiny_tokenizer))
    for state in states():
        first = memo.prior(state, CANDIDATES)
        calls = memo.stats.prior_calls
        assert memo.prior(state, CANDIDATES) == first == fresh.prior(state, CANDIDATES)
        assert memo.act(state, CANDIDATES) == fresh.act(state, CANDIDATES)
        assert memo.critic(state) == memo.critic(state) == fresh.critic(state)
        assert memo.stats.prior_calls == calls  # the repeats reached no model
    assert memo.stats.memo_hits == 3 * len(states())
    # other candidates are another question
    assert len(memo.prior(states()[0], CANDIDATES[:2])) == 2
    assert memo.stats.memo_hits == 3 * len(states())


def _tree(policy, cfg: SearchConfig, env, task) -> dict:
    data = MCTS(env, policy, cfg).search(task).to_json()
    data["stats"].pop("seconds")
    return json.loads(json.dumps(data))


@pytest.mark.parametrize("expansion", ["top_k", "sample"])
def test_search_builds_the_same_tree_with_fewer_calls(expansion: str):
    cfg = SearchConfig(simulations=3, max_depth=4, width=3, max_moves=6, seed=7,
                       expansion=expansion, gamma=0.9)
    weights = {"go b": 2.0, "go a": 1.5, "take key": 3.0, "open door": 3.0}
    plain, memo = FakePolicy(weights, 0.8), FakePolicy(weights, 0.8)
    off = _tree(plain, cfg.model_copy(update={"memoise": False}), FakeEnv(max_steps=6), TASK)
    on = _tree(memo, cfg, FakeEnv(max_steps=6), TASK)
    assert on == off
    asked = sum(plain.calls.values())
    assert 0 < sum(memo.calls.values()) < asked


@pytest.mark.slow
def test_real_games_same_trees_fewer_forwards(base_model):
    cfg = search_preset("tiny", max_moves=6, max_depth=4, simulations=3, width=3, c_puct=5.0,
                        use_critic=True, critic_threshold=0.0)
    tasks = GeneratedTasks().tasks("train")[:2]
    trees, stats = {}, {}
    for memoise in (False, True):
        policy = HFPolicy.from_config(PolicyConfig(model=str(base_model), dtype="float32"))
        env = AlfworldEnv(max_steps=cfg.max_moves)
        run = cfg.model_copy(update={"memoise": memoise})
        trees[memoise] = [_tree(policy, run, env, task) for task in tasks]
        stats[memoise] = policy.stats.as_dict()
    assert trees[True] == trees[False]
    assert stats[True]["memo_hits"] > 0 and stats[False]["memo_hits"] == 0
    assert stats[True]["calls"] + stats[True]["memo_hits"] == stats[False]["calls"]
