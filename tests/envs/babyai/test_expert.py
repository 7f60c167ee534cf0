"""The expert (minigrid's BabyAI bot) solves the test tasks and leaves the engine alone."""

from __future__ import annotations

import pytest

from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.envs.babyai.expert import bot_plan
from mctsep.envs.babyai.levels import TASK_TYPES
from mctsep.envs.babyai.tasks import parse_task_id
from mctsep.envs.expert_replay import replay_expert
from tests.envs.babyai.helpers import of_level, world


@pytest.mark.parametrize("level", TASK_TYPES)
def test_the_bot_solves_the_first_20_test_seeds(level: str) -> None:
    env = BabyAIEnv(max_steps=10_000)
    for task in of_level(level, 20):
        result = replay_expert(env, task)  # every action admissible, won at the last step
        assert result.won and not result.reason, (task.id, result.reason)


def test_the_plan_starts_from_the_tasks_start_and_touches_nothing() -> None:
    env = BabyAIEnv(max_steps=500)
    task = of_level("PickupLoc")[0]
    env.reset(task)
    plan = env.expert()
    env.step("turn left")
    env.step("turn left")
    here = world(env)
    assert env.expert() == plan  # the same plan from the start, whatever the current state
    assert world(env) == here
    level, seed = parse_task_id(task.id)
    assert bot_plan(level.gym_id, seed) == plan
    assert BabyAIEnv().expert() is None  # no task yet


def test_a_step_limit_the_bot_cannot_meet_gives_no_plan() -> None:
    task = of_level("Open")[0]
    level, seed = parse_task_id(task.id)
    plan = bot_plan(level.gym_id, seed)
    assert plan is not None and len(plan) > 1
    assert bot_plan(level.gym_id, seed, limit=len(plan) - 1) is None
