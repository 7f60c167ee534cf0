"""A scripted WebShop shopper that knows the goal: imitation data, never an agent to evaluate.

The plan: search the instruction text; if the goal's product is among the results, page to it
with ``Next >`` and open it; click each goal option value the item page offers; ``Buy Now``.
When the instruction's search does not return the product (WebShop shows at most 50
results), go ``Back to Search`` and search the product's title, then its WebShop query, the
first that returns it. Every action is played on a private copy of the state through the
engine's own ``transition`` (passed in: this module does not import the engine), so the plan
is exactly what the env will do; None when no query finds the product, or the plan would not
fit in ``max_steps`` actions.

Buying the goal's product with the goal's options scores 1.0 unless WebShop's reward itself
misses an attribute (its fuzzy and text matching is not exhaustive): ``run_expert`` measures it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from mctsep.core.types import Task
from mctsep.envs.base import Env
from mctsep.envs.webshop.actions import search_action
from mctsep.envs.webshop.goals import Goal
from mctsep.envs.webshop.pages import PRODUCT_WINDOW, PageState, View, clickables

# One engine step on plain data: the page after ``action``, or None where it is invalid.
Transition = Callable[[PageState, str], PageState | None]


class _Player:
    def __init__(self, play: Transition) -> None:
        self.play = play
        self.state = PageState()
        self.plan: list[str] = []

    def do(self, action: str) -> bool:
        state = self.play(self.state, action)
        if state is None:
            return False
        self.state = state
        self.plan.append(action)
        return True


def _goal_option_values(goal: Goal) -> list[str]:
    options = goal["goal_options"]
    values = options.values() if isinstance(options, dict) else options
    return [str(v).lower() for v in values]


def expert_plan(goal: Goal, view: View, product: dict[str, Any] | None, play: Transition,
                max_steps: int = 15) -> list[str] | None:
    """The scripted plan from the search page to buying ``goal``'s ``product``, each action
    played through ``play`` (the engine's own transition), or None."""
    target = goal["asin"]
    if product is None:
        return None
    player = _Player(play)
    queries = [view.instruction_text, product["Title"], product["query"]]
    for i, query in enumerate(queries):
        if i and not player.do("click[back to search]"):
            return None
        if not player.do(search_action(query)):
            return None
        if target in player.state.results:
            break
    else:
        return None
    rank = player.state.results.index(target)
    for _ in range(rank // PRODUCT_WINDOW):
        if not player.do("click[next >]"):
            return None
    if not player.do(f"click[{target.lower()}]"):
        return None
    for value in _goal_option_values(goal):
        table = clickables(player.state, view)
        if value in table and table[value].kind == "option":
            player.do(f"click[{value}]")
    if not player.do("click[buy now]"):
        return None
    return player.plan if len(player.plan) <= max_steps else None


def run_expert(env: Env, tasks: Iterable[Task]) -> list[float]:
    """Play the expert's plan on each task in ``env``; its final reward per task (0.0 where
    it has no plan)."""
    rewards = []
    for task in tasks:
        env.reset(task)
        plan = env.expert()
        reward = 0.0
        for action in plan or []:
            step = env.step(action)
            reward = step.reward
            if step.done:
                break
        rewards.append(reward)
    return rewards
