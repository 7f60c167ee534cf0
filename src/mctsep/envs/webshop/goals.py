"""WebShop's goals and its test / eval / train split, as the benchmark's own code builds them.

Goals come from ``get_synthetic_goals`` / ``get_human_goals`` (``web_agent_site/engine/goal.py``):
one synthetic goal per product with an instruction and per combination of its option values
(option names sorted), or one human goal per human instruction with attributes; each gets a
``price_upper`` drawn from ``PRICE_RANGE`` just above the product's price and a sampling
``weight``. WebShop's text env (``SimServer``) then shuffles them with ``random.seed(233);
random.shuffle(goals)``; a private ``random.Random(233)`` gives the identical permutation
without touching the global generator. The baselines (``baseline_models/env.py``, ``WebEnv``)
split the shuffled list by index: test = goals 0-499, eval = 500-1499, train = the rest.

On the small (1000-product) set this gives (synthetic, the default goal set):

    6910 goals: test 500, eval 1000, train 5410

and 13 human goals (test 13, eval 0, train 0): the small set holds human instructions for 13
products only, so "human" is a smoke-test set there. Product categories, used as task types:
beauty, electronics, fashion, garden, grocery (``TASK_TYPES``).

One difference from WebShop: it draws ``price_upper`` from the *unseeded* global ``random``
(so its goal texts, which state the price limit, change from run to run); here the draws come
from ``random.Random(seed)`` (``GOAL_SEED``) in WebShop's order, so a task id names the same
goal text on every machine.

A task is ``Task(id="webshop:<goal set>/<index>", goal=<instruction text>, task_type=<product
category>, source=<index>, env="webshop")``, where index is the goal's place in the shuffled list.
"""

from __future__ import annotations

import functools
import itertools
import random
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

from mctsep.core.errors import EnvError
from mctsep.core.types import Task
from mctsep.envs.webshop.layout import data_root
from mctsep.envs.webshop.products import PRICE_SEED, Catalog, Product, load_catalog

PRICE_RANGE = [10.0 * i for i in range(1, 100)]
SHUFFLE_SEED = 233  # SimServer: random.seed(233); random.shuffle(self.goals)
GOAL_SEED = 0  # seeds the price_upper draws (WebShop: unseeded global random)
GOAL_SETS = ("synthetic", "human")
SPLITS = ("test", "eval", "train")
TEST_END, EVAL_END = 500, 1500  # baseline_models/env.py: range(500), range(500, 1500), rest
TASK_TYPES = ("beauty", "electronics", "fashion", "garden", "grocery")
ENV_NAME = "webshop"
_TASK_ID = re.compile(r"^webshop:(synthetic|human)/(\d+)$")

Goal = dict[str, Any]


def _price_upper(rng: random.Random, price: float) -> tuple[float, str]:
    price_range = [p for p in PRICE_RANGE if p > price][:4]
    if len(price_range) >= 2:
        _, price_upper = sorted(rng.sample(price_range, 2))
        return price_upper, f", and price lower than {price_upper:.2f} dollars"
    return 1000000, ""


def get_human_goals(products: list[Product], prices: dict[str, float],
                    rng: random.Random) -> list[Goal]:
    """WebShop's ``get_human_goals``: one goal per human instruction that names attributes."""
    goals: list[Goal] = []
    for item in products:
        asin = item["asin"]
        if "instructions" not in item:
            continue
        for product in item["instructions"]:
            attributes = product["instruction_attributes"]
            if len(attributes) == 0:
                continue
            price_upper, price_text = _price_upper(rng, prices[asin])
            goals.append({
                "asin": asin,
                "category": item["category"],
                "query": item["query"],
                "name": item["name"],
                "product_category": item["product_category"],
                "instruction_text": product["instruction"].strip(".") + price_text,
                "attributes": attributes,
                "price_upper": price_upper,
                "goal_options": product["instruction_options"],
            })
    for goal in goals:
        goal["weight"] = 1
    return goals


def get_synthetic_goals(products: list[Product], prices: dict[str, float],
                        rng: random.Random) -> list[Goal]:
    """WebShop's ``get_synthetic_goals``: one goal per product and option-value combination."""
    goals: list[Goal] = []
    cnt_atts: defaultdict[str, int] = defaultdict(int)
    for product in products:
        if product.get("instruction_text") is None:
            continue
        asin = product["asin"]
        attributes = product["instruction_attributes"]
        if not attributes:
            raise EnvError(f"WebShop product {asin} has an instruction but no instruction "
                           "attributes (WebShop asserts there are some); restore "
                           "data/items_ins_v2_1000.json from WebShop's data set-up")
        price_upper, price_text = _price_upper(rng, prices[asin])
        instruction_text = product["instruction_text"]
        options = product["options"]
        option_names = sorted(options)
        for combination in itertools.product(*(options[name] for name in option_names)):
            goal_options = dict(zip(option_names, combination, strict=True))
            option_text = ", and ".join(f"{k}: {v}" for k, v in goal_options.items())
            option_text = " with " + option_text if option_text else ""
            goals.append({
                "asin": asin,
                "category": product["category"],
                "query": product["query"],
                "name": product["Title"],  # WebShop sets name twice; the Title wins
                "product_category": product["product_category"],
                "instruction_text": f"{instruction_text}{option_text}{price_text}",
                "attributes": attributes,
                "price_upper": price_upper,
                "goal_options": goal_options,
            })
            for att in attributes:
                cnt_atts[att] += 1
    for goal in goals:
        attrs = goal["attributes"]
        goal["weight"] = sum(1.0 / cnt_atts[a] for a in attrs) / len(attrs)
    return goals


def build_goals(catalog: Catalog, goal_set: str = "synthetic", seed: int = GOAL_SEED) -> list[Goal]:
    """The goals of ``goal_set`` in WebShop's shuffled order (the order split indices refer to)."""
    _check_goal_set(goal_set)
    rng = random.Random(seed)
    make = get_synthetic_goals if goal_set == "synthetic" else get_human_goals
    goals = make(catalog.products, catalog.prices, rng)
    random.Random(SHUFFLE_SEED).shuffle(goals)
    return goals


def load_goals(data_path: str | Path | None = None, goal_set: str = "synthetic") -> list[Goal]:
    """``build_goals`` for a data folder, once per process (shared: do not mutate the dicts)."""
    _check_goal_set(goal_set)
    return _load_goals(data_root(data_path).resolve(), goal_set)


@functools.lru_cache(maxsize=8)
def _load_goals(root: Path, goal_set: str) -> list[Goal]:
    return build_goals(load_catalog(root, PRICE_SEED), goal_set)


def _check_goal_set(goal_set: str) -> None:
    if goal_set not in GOAL_SETS:
        raise EnvError(f"unknown WebShop goal set '{goal_set}': choose one of "
                       f"{', '.join(GOAL_SETS)}")


def split_range(split: str, n_goals: int) -> range:
    """The goal indices of ``split`` (``baseline_models/env.py``'s ranges, clipped to n)."""
    if split == "test":
        return range(min(TEST_END, n_goals))
    if split == "eval":
        return range(min(TEST_END, n_goals), min(EVAL_END, n_goals))
    if split == "train":
        return range(min(EVAL_END, n_goals), n_goals)
    raise EnvError(f"no WebShop split '{split}': choose one of {', '.join(SPLITS)}")


def task_id(goal_set: str, index: int) -> str:
    return f"{ENV_NAME}:{goal_set}/{index}"


def parse_task_id(tid: str) -> tuple[str, int]:
    """``webshop:<goal set>/<index>`` -> (goal set, index); EnvError for anything else."""
    match = _TASK_ID.match(tid)
    if not match:
        raise EnvError(f"'{tid}' is not a WebShop task id: expected webshop:synthetic/<index> or "
                       "webshop:human/<index> (list tasks with WebShopTasks)")
    return match.group(1), int(match.group(2))


class WebShopTasks:
    """WebShop's goals as mctsep tasks (``envs.base.TaskSource``): splits test, eval, train.

    ``goal_set`` picks the synthetic goals (default; what WebShop's small set is evaluated on)
    or the human ones (13 on the small set). Task order within a split is goal-index order.
    """

    def __init__(self, data_path: str | Path | None = None, goal_set: str = "synthetic") -> None:
        _check_goal_set(goal_set)
        self.root = data_root(data_path).resolve()
        self.goal_set = goal_set
        self._cache: dict[str, list[Task]] = {}

    @property
    def goals(self) -> list[Goal]:
        return _load_goals(self.root, self.goal_set)

    def splits(self) -> list[str]:
        n = len(self.goals)
        return [s for s in SPLITS if len(split_range(s, n))]

    def tasks(self, split: str) -> list[Task]:
        if split not in self._cache:
            goals = self.goals
            self._cache[split] = [self.task(i, goals[i]) for i in split_range(split, len(goals))]
        return list(self._cache[split])

    def task(self, index: int, goal: Goal | None = None) -> Task:
        goal = goal if goal is not None else self.goals[index]
        return Task(
            id=task_id(self.goal_set, index),
            goal=goal["instruction_text"],
            task_type=goal["category"],
            source=str(index),
            env=ENV_NAME,
        )

    def split_sizes(self) -> dict[str, int]:
        n = len(self.goals)
        return {s: len(split_range(s, n)) for s in SPLITS}
