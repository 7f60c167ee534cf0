"""search.lockstep: K trees advanced together are the trees searched one by one (fake world
with a batching fake policy; real generated games with a tiny HF model in float32)."""

from __future__ import annotations

import json
from collections.abc import Sequence

import pytest

from mctsep.config import PolicyConfig, SearchConfig, search_preset
from mctsep.core.state import State
from mctsep.envs.alfworld import AlfworldEnv
from mctsep.envs.alfworld.generated import GeneratedTasks
from mctsep.policy.backends.hf.policy import HFPolicy
from mctsep.search.lockstep import answer_all, search_lockstep
from mctsep.search.mcts import MCTS, Ask
from tests.search.fakes import FakeEnv, FakePolicy, FakeTasks

WEIGHTS = {"go b": 2.0, "go a": 1.5, "take key": 3.0, "open door": 3.0}


class BatchingPolicy(FakePolicy):
    """The fake policy with batched entry points, counting how many questions each batch held."""

    def __init__(self) -> None:
        super().__init__(WEIGHTS, critic_value=0.8)
        self.batches: list[int] = []

    def prior_many(self, asks: Sequence[tuple[State, Sequence[str]]]) -> list[list[float]]:
        self.batches.append(len(asks))
        return [self.prior(s, c) for s, c in asks]

    def critic_many(self, states: Sequence[State]) -> list[float]:
        self.batches.append(len(states))
        return [self.critic(s) for s in states]


def _json(tree) -> str:
    data = tree.to_json()
    data["stats"].pop("seconds")
    return json.dumps(data, sort_keys=True)


def _alone(make_env, policy, cfg, tasks) -> dict[str, str]:
    mcts = MCTS(make_env(), policy, cfg)
    return {t.id: _json(mcts.search(t)) for t in tasks}


def _together(make_env, policy, cfg, tasks, k: int) -> dict[str, str]:
    found: dict[str, str] = {}
    slots = [MCTS(make_env(), policy, cfg) for _ in range(k)]
    search_lockstep(slots, tasks, policy, lambda task, tree: found.update({task.id: _json(tree)}))
    return found


@pytest.mark.parametrize("memoise", [True, False])
def test_lockstep_trees_equal_trees_searched_alone(memoise: bool):
    cfg = SearchConfig(simulations=3, max_depth=4, width=3, max_moves=6, seed=7,
                       expansion="sample", gamma=0.9, memoise=memoise)
    tasks = FakeTasks().tasks("train")
    alone = _alone(lambda: FakeEnv(max_steps=6), FakePolicy(WEIGHTS, 0.8), cfg, tasks)
    batching = BatchingPolicy()
    together = _together(lambda: FakeEnv(max_steps=6), batching, cfg, tasks, k=4)
    assert together == alone and len(set(alone.values())) > 1  # sampled: the trees differ
    assert max(batching.batches) > 1  # questions of several trees went in one call


def test_answer_all_keeps_order_and_answers_act_as_the_prior_argmax():
    state = State("open the door", "start")
    asks = [Ask("critic", state), Ask("act", state, ("go a", "go b")),
            Ask("prior", state, ("go a", "look"))]
    for policy in (FakePolicy(WEIGHTS, 0.8), BatchingPolicy()):
        got = answer_all(policy, asks)
        assert got == [0.8, "go b", [1.5 / 2.5, 1.0 / 2.5]]


@pytest.mark.slow
def test_lockstep_on_real_games_with_a_tiny_model(base_model):
    cfg = search_preset("tiny", max_moves=5, max_depth=3, simulations=3, width=3, c_puct=5.0,
                        use_critic=True, critic_threshold=0.0)
    tasks = GeneratedTasks().tasks("train")[:3]
    policy = HFPolicy.from_config(PolicyConfig(model=str(base_model), dtype="float32"))

    def make_env():
        return AlfworldEnv(max_steps=cfg.max_moves)

    mcts = MCTS(make_env(), policy, cfg)
    alone = {t.id: mcts.search(t).decisions() for t in tasks}
    forwards_alone = policy.stats.forwards
    policy.reset_cache()
    together: dict[str, str] = {}
    slots = [MCTS(make_env(), policy, cfg) for _ in range(3)]
    search_lockstep(slots, tasks, policy, lambda t, tree: together.update({t.id: tree.decisions()}))
    # batched forwards round in the last digits: what the searches decided is compared
    assert together == alone
    assert policy.stats.forwards - forwards_alone < forwards_alone
