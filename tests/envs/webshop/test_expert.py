"""The scripted expert: exact plans that buy the goal's product with the goal's options."""

from __future__ import annotations

from pathlib import Path

import pytest

from mctsep.envs.webshop.engine import WebShopEnv
from mctsep.envs.webshop.expert import run_expert
from mctsep.envs.webshop.goals import WebShopTasks


@pytest.fixture(scope="module")
def tasks(webshop_data: Path):
    return WebShopTasks(webshop_data).tasks("test")


def test_plan_of_the_first_test_goal(webshop_data: Path, tasks) -> None:
    env = WebShopEnv(data_path=webshop_data)
    env.reset(tasks[0])
    assert env.expert() == [f"search[{tasks[0].goal.lower()}]", "click[b0743jkhbv]",
                            'click[28" x 28"]', "click[buy now]"]


def test_expert_plan_plays_exactly_and_leaves_the_env_alone(webshop_data: Path, tasks) -> None:
    env = WebShopEnv(data_path=webshop_data)
    env.reset(tasks[1])
    env.step(f"search[{tasks[1].goal.lower()}]")
    page = env.page
    plan = env.expert()  # from the task's start, whatever the current state
    assert env.page == page
    env.reset(tasks[1])
    assert plan is not None
    steps = [env.step(a) for a in plan]
    assert all(not s.done for s in steps[:-1])
    assert steps[-1].done and steps[-1].won


def test_fallback_search_by_title(webshop_data: Path, tasks) -> None:
    # the instruction's search does not return this goal's product among its 50 results
    env = WebShopEnv(data_path=webshop_data)
    env.reset(tasks[444])
    plan = env.expert()
    assert plan is not None and plan[1] == "click[back to search]"
    assert plan[2].startswith("search[retro manufacturing hb-116-117-37-73 hermosa")
    assert run_expert(WebShopEnv(data_path=webshop_data), [tasks[444]]) == [1.0]


def test_no_plan_when_it_does_not_fit_the_step_cap(webshop_data: Path, tasks) -> None:
    env = WebShopEnv(max_steps=3, data_path=webshop_data)
    env.reset(tasks[0])
    assert env.expert() is None
    assert run_expert(WebShopEnv(max_steps=3, data_path=webshop_data), tasks[:1]) == [0.0]


def test_human_goals_too(webshop_data: Path) -> None:
    human = WebShopTasks(webshop_data, goal_set="human").tasks("test")
    assert run_expert(WebShopEnv(data_path=webshop_data), human) == [1.0] * 13


def test_mean_reward_on_the_first_50_test_goals(webshop_data: Path, tasks) -> None:
    rewards = run_expert(WebShopEnv(data_path=webshop_data), tasks[:50])
    mean = sum(rewards) / len(rewards)
    print(f"\nexpert mean reward, first 50 WebShop test goals: {mean:.4f}")
    assert mean >= 0.9
