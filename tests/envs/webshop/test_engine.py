"""WebShopEnv: WebShop's step rules, invalid actions, snapshots, determinism, the step cap and
the real reward at purchase."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from mctsep.core.errors import EnvError
from mctsep.core.types import Snapshot
from mctsep.envs.base import Env, FreeText, IdleActions
from mctsep.envs.webshop.engine import WebShopEnv, parse_action, world
from mctsep.envs.webshop.goals import WebShopTasks
from mctsep.envs.webshop.pages import ITEM, RESULTS, SEARCH, SUB


@pytest.fixture(scope="module")
def tasks(webshop_data: Path):
    return WebShopTasks(webshop_data).tasks("test")


@pytest.fixture()
def env(webshop_data: Path, tasks) -> WebShopEnv:
    env = WebShopEnv(data_path=webshop_data)
    env.reset(tasks[0])
    return env


def query(task) -> str:
    return f"search[{task.goal.lower()}]"


def test_protocol_and_search_page(env: WebShopEnv, tasks) -> None:
    assert isinstance(env, Env) and isinstance(env, FreeText)
    assert env.search_bar() and env.free_text() == "search[{}]"
    assert env.actions() == [query(tasks[0])]
    step = env.step(env.actions()[0])
    assert (step.reward, step.done, step.won, step.progress) == (0.0, False, False, 0.0)
    assert env.page.kind == RESULTS and not env.search_bar() and env.free_text() is None


def test_parse_action_is_webshops_regex() -> None:
    assert parse_action("search[red shoes]") == ("search", "red shoes")
    assert parse_action("click[a]b]") == ("click", "a]b")
    assert parse_action("search[a [b] c]") == ("search[a ", "b] c")  # greedy, as WebShop
    assert parse_action("click[]") == ("click[]", None)
    assert parse_action("click[x] trailing") == ("click", "x")


@pytest.mark.parametrize("action", [
    "click[nonexistent]", "click[search]", "foo", "search[]", "CLICK[back to search]",
    "click[buy now]", "click[description]", "search[another query]", "click[b0743jkhbv] x]",
])
def test_invalid_actions_change_nothing(env: WebShopEnv, tasks, action: str) -> None:
    before = env.step(query(tasks[0])).observation  # a results page
    page, actions = env.page, env.actions()
    step = env.step(action)
    assert step.observation == before
    assert (step.reward, step.done, step.won) == (0.0, False, False)
    assert env.page == page and env.actions() == actions
    assert env.steps == 2  # an invalid action still counts


def test_click_arguments_are_lower_cased(env: WebShopEnv, tasks) -> None:
    env.step(query(tasks[0]).upper().replace("SEARCH[", "search["))
    upper = env.page
    env.reset(tasks[0])
    env.step(query(tasks[0]))
    assert env.page == upper  # the keywords were lower-cased
    env.step("click[NEXT >]")
    assert env.page.page == 2
    env.step("click[B07JMS4SL4]")
    assert env.page.kind == ITEM and env.page.asin == "B07JMS4SL4"


def test_navigation_follows_webshops_receive(env: WebShopEnv, tasks) -> None:
    env.step(query(tasks[0]))
    env.step("click[next >]")
    env.step("click[b07t9lzkm7]")
    assert (env.page.kind, env.page.page) == (ITEM, 2)
    env.step("click[description]")
    assert (env.page.kind, env.page.sub_page) == (SUB, "Description")
    env.step("click[< prev]")  # sub-page -> its item page
    assert env.page.kind == ITEM and env.page.asin == "B07T9LZKM7"
    env.step("click[< prev]")  # item page -> the results page it came from
    assert (env.page.kind, env.page.page, env.page.asin) == (RESULTS, 2, None)
    assert env.page.visited == {"B07T9LZKM7"}
    env.step("click[< prev]")
    assert env.page.page == 1
    env.step("click[back to search]")
    assert env.page.kind == SEARCH and env.page.visited == frozenset()
    assert env.search_bar()


def test_options_persist_until_the_next_results_page(env: WebShopEnv, tasks) -> None:
    env.reset(tasks[1])
    env.step(query(tasks[1]))
    env.step("click[b09qcp4579]")
    env.step("click[blue]")
    env.step("click[black]")  # same group: replaces the value, keeps its place
    env.step("click[small]")
    assert env.page.options == (("color", "black"), ("size", "small"))
    env.step("click[features]")
    env.step("click[< prev]")
    assert env.page.options == (("color", "black"), ("size", "small"))
    env.step("click[< prev]")
    assert env.page.options == ()


def test_snapshot_restore_after_divergent_play(env: WebShopEnv, tasks, webshop_data: Path) -> None:
    env.step(query(tasks[0]))
    env.step("click[b0743jkhbv]")
    snap = env.snapshot()
    obs, actions = env.observation(), env.actions()
    env.step('click[20" x 20"]')
    env.step("click[back to search]")
    env.step("search[red shoes]")
    assert env.observation() != obs
    env.restore(snap)
    assert (env.observation(), env.actions(), env.steps) == (obs, actions, 2)
    # the restored env plays on identically to one that never diverged
    fresh = WebShopEnv(data_path=webshop_data)
    fresh.reset(tasks[0])
    for a in snap.actions:
        fresh.step(a)
    assert env.step("click[buy now]") == fresh.step("click[buy now]")
    # another instance restores it too, and the replay fallback gives the same state
    other = WebShopEnv(data_path=webshop_data)
    other.restore(snap)
    assert (other.observation(), other.actions()) == (obs, actions)
    slow = WebShopEnv(data_path=webshop_data)
    slow.restore(Snapshot(snap.task, snap.actions, None))
    assert slow.page == other.page and slow.steps == 2


def test_snapshot_restores_a_finished_episode(env: WebShopEnv, tasks) -> None:
    env.step(query(tasks[0]))
    env.step("click[b0743jkhbv]")
    before = env.snapshot()
    env.step("click[buy now]")
    after = env.snapshot()
    env.restore(before)
    assert not env.done and env.actions()
    env.restore(after)
    assert env.done and env.actions() == []
    with pytest.raises(RuntimeError, match="episode ended"):
        env.step("click[back to search]")


def test_deterministic_given_task_and_actions(webshop_data: Path, tasks) -> None:
    plan = [query(tasks[3]), "click[next >]", "click[next >]", "click[< prev]"]
    runs = []
    for _ in range(2):
        env = WebShopEnv(data_path=webshop_data)
        obs = [env.reset(tasks[3])]
        obs += [env.step(action).observation for action in plan]
        obs.append(env.step(env.actions()[-1]).observation)  # the page's last product
        obs.append(env.step("click[reviews]").observation)
        runs.append(obs)
    assert runs[0] == runs[1]
    assert runs[0][4] == runs[0][2] != runs[0][3]  # back from page 3 shows page 2 again


def test_step_cap(webshop_data: Path, tasks) -> None:
    env = WebShopEnv(max_steps=3, data_path=webshop_data)
    env.reset(tasks[0])
    assert not env.step(query(tasks[0])).done
    assert not env.step("click[nothing]").done
    last = env.step("click[b0743jkhbv]")
    assert (last.done, last.reward, last.won, last.progress) == (True, 0.0, False, 0.0)
    assert env.actions() == [] and not env.search_bar()
    with pytest.raises(RuntimeError, match="episode ended"):
        env.step("click[buy now]")
    assert WebShopEnv(data_path=webshop_data).max_steps == 15


def test_idle_actions_are_the_options_already_selected(env: WebShopEnv, tasks) -> None:
    assert isinstance(env, IdleActions)
    env.reset(tasks[1])
    assert env.idle_actions() == []  # the search page
    env.step(query(tasks[1]))
    assert env.idle_actions() == []  # a results page: every click goes somewhere
    env.step("click[b09qcp4579]")
    assert env.idle_actions() == []  # nothing selected yet
    env.step("click[blue]")
    assert env.idle_actions() == ["click[blue]"]
    page = env.page
    env.step("click[blue]")
    assert env.page == page  # idle indeed: only the step count moved
    env.step("click[black]")  # the same group: blue is a choice again
    env.step("click[small]")
    assert sorted(env.idle_actions()) == ["click[black]", "click[small]"]
    assert set(env.idle_actions()) <= set(env.actions())


def test_buying_the_goal_product_with_its_options_wins(env: WebShopEnv, tasks) -> None:
    env.step(query(tasks[0]))
    env.step("click[b0743jkhbv]")
    env.step('click[28" x 28"]')
    step = env.step("click[buy now]")
    assert (step.reward, step.done, step.won, step.progress) == (1.0, True, True, 1.0)


def test_buying_with_a_wrong_option_scores_webshops_partial_reward(env: WebShopEnv,
                                                                   tasks) -> None:
    env.step(query(tasks[0]))
    env.step("click[b0743jkhbv]")
    env.step('click[16" x 16"]')  # size is matched exactly: the option is missed
    step = env.step("click[buy now]")
    # 3 attributes + 0 of 1 option + price, over 3 + 1 + 1
    assert step.reward == pytest.approx(4 / 5)
    assert step.done and not step.won and step.progress == step.reward


def test_one_world_per_folder(webshop_data: Path) -> None:
    a, b = WebShopEnv(data_path=webshop_data), WebShopEnv(data_path=webshop_data)
    assert a.world is b.world is world(webshop_data)


def test_bad_inputs_raise_env_errors(webshop_data: Path, tasks) -> None:
    with pytest.raises(EnvError, match="observation mode 'html'"):
        WebShopEnv(data_path=webshop_data, observation_mode="html")
    env = WebShopEnv(data_path=webshop_data)
    with pytest.raises(EnvError, match="not a WebShop task id"):
        env.reset(dataclasses.replace(tasks[0], id="alfworld/x"))
    with pytest.raises(EnvError, match="other data or seeds"):
        env.reset(dataclasses.replace(tasks[0], goal="buy anything"))
    with pytest.raises(EnvError, match="only 6910 synthetic goals"):
        env.reset(dataclasses.replace(tasks[0], id="webshop:synthetic/99999"))
    with pytest.raises(RuntimeError, match="before reset"):
        env.actions()


def test_special_searches(env: WebShopEnv) -> None:
    env.step("search[<c> grocery]")
    assert len(env.page.results) == 117
    env.reset(env.task)
    env.step("search[<q> console tables]")
    assert "B06Y3VLDFB" in env.page.results
    env.reset(env.task)
    before = env.observation()
    assert env.step("search[<c>]").observation == before  # WebShop raises; invalid here
