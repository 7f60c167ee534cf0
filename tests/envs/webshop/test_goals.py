"""Goals, their shuffle and the test / eval / train split, as WebShop and its baselines do."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from mctsep.core.errors import EnvError
from mctsep.envs.base import TaskSource
from mctsep.envs.webshop.goals import (
    GOAL_SEED,
    SHUFFLE_SEED,
    TASK_TYPES,
    WebShopTasks,
    build_goals,
    get_synthetic_goals,
    parse_task_id,
)
from mctsep.envs.webshop.products import load_catalog

FIRST_TEST_GOAL = (
    'Find me double sided, machine washable decorative pillows with printing technology with '
    'size: 28" x 28", and price lower than 50.00 dollars'
)


@pytest.fixture(scope="module")
def synthetic(webshop_data: Path) -> WebShopTasks:
    return WebShopTasks(webshop_data)


def test_goal_counts_and_split_sizes(synthetic: WebShopTasks, webshop_data: Path) -> None:
    source: TaskSource = synthetic  # the protocol (not runtime-checkable): splits + tasks
    assert callable(source.splits) and callable(source.tasks)
    assert len(synthetic.goals) == 6910
    assert synthetic.splits() == ["test", "eval", "train"]
    assert synthetic.split_sizes() == {"test": 500, "eval": 1000, "train": 5410}
    human = WebShopTasks(webshop_data, goal_set="human")
    assert len(human.goals) == 13
    assert human.splits() == ["test"]
    assert human.split_sizes() == {"test": 13, "eval": 0, "train": 0}
    assert human.tasks("eval") == []
    print("\nWebShop split sizes: synthetic", synthetic.split_sizes(), "human",
          human.split_sizes())


def test_split_is_a_partition_with_test_first(synthetic: WebShopTasks) -> None:
    by_split = {s: synthetic.tasks(s) for s in synthetic.splits()}
    indices = {s: [int(t.source) for t in ts] for s, ts in by_split.items()}
    assert indices["test"] == list(range(500))
    assert indices["eval"] == list(range(500, 1500))
    assert indices["train"] == list(range(1500, 6910))
    ids = [t.id for ts in by_split.values() for t in ts]
    assert len(ids) == len(set(ids)) == 6910


def test_first_test_goal_is_pinned(synthetic: WebShopTasks) -> None:
    task = synthetic.tasks("test")[0]
    assert task.id == "webshop:synthetic/0"
    assert task.goal == FIRST_TEST_GOAL
    assert (task.task_type, task.source, task.env) == ("garden", "0", "webshop")
    goal = synthetic.goals[0]
    assert goal["asin"] == "B0743JKHBV"
    assert goal["goal_options"] == {"size": '28" x 28"'}
    assert goal["price_upper"] == 50.0


def test_shuffle_is_webshops_global_seed_233_permutation(webshop_data: Path) -> None:
    catalog = load_catalog(webshop_data)
    unshuffled = get_synthetic_goals(catalog.products, catalog.prices, random.Random(GOAL_SEED))
    saved = random.getstate()
    try:
        expected = list(unshuffled)
        random.seed(SHUFFLE_SEED)  # exactly what SimServer does
        random.shuffle(expected)
    finally:
        random.setstate(saved)
    assert build_goals(catalog) == expected
    assert expected != unshuffled


def test_goals_follow_webshops_rules(synthetic: WebShopTasks) -> None:
    catalog = load_catalog(synthetic.root)
    for goal in synthetic.goals:
        product = catalog.by_asin[goal["asin"]]
        price = catalog.prices[goal["asin"]]
        assert goal["instruction_text"].startswith(product["instruction_text"])
        assert set(goal["goal_options"]) == set(product["options"])
        assert all(goal["goal_options"][k] in product["options"][k] for k in goal["goal_options"])
        if goal["price_upper"] != 1000000:
            assert price < goal["price_upper"] <= price + 40
            assert goal["instruction_text"].endswith(
                f", and price lower than {goal['price_upper']:.2f} dollars")
        assert goal["weight"] > 0
    # one goal per product and option combination
    assert sum(1 for g in synthetic.goals if g["asin"] == "B0743JKHBV") == len(
        catalog.by_asin["B0743JKHBV"]["options"]["size"])


def test_task_types_are_the_product_categories(synthetic: WebShopTasks) -> None:
    types = {t.task_type for s in synthetic.splits() for t in synthetic.tasks(s)}
    assert types == set(TASK_TYPES) == {"beauty", "electronics", "fashion", "garden", "grocery"}


def test_bad_names_raise_env_errors(synthetic: WebShopTasks, webshop_data: Path) -> None:
    with pytest.raises(EnvError, match="choose one of test, eval, train"):
        synthetic.tasks("valid")
    with pytest.raises(EnvError, match="choose one of synthetic, human"):
        WebShopTasks(webshop_data, goal_set="all")
    with pytest.raises(EnvError, match="not a WebShop task id"):
        parse_task_id("webshop:synthetic/x")
    assert parse_task_id("webshop:human/12") == ("human", 12)
