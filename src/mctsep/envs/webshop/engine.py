"""WebShop's text env behind mctsep's Env protocol, offline and with exact O(1) snapshots.

The step logic is WebShop's ``WebAgentTextEnv.step`` + ``SimServer.receive`` as one pure
function (``transition``) over immutable page states (``pages.PageState``):

* actions are parsed by WebShop's ``parse_action`` regex and their argument lower-cased;
* ``search[<keywords>]`` (non-empty) runs the search and shows results page 1, 10 a page;
  ``<r>``, ``<a> attr``, ``<c> category`` and ``<q> query`` keywords are WebShop's special
  searches (random sample, attribute, category, query);
* ``click[<text>]`` must be one of the page's clickables (``pages.clickables``) and not
  ``search``, and is dispatched by name exactly as ``receive`` does (``buy now``,
  ``back to search``, ``next >`` / ``< prev`` by the URL's page name, the sub-pages, else an
  item page: a product link opens it, an option radio selects that option);
* anything else changes nothing: the same observation, reward 0, not done.

``click[buy now]`` scores the purchase with WebShop's reward (``reward.goal_reward``) and ends
the episode: ``Step.reward`` = ``Step.progress`` = that reward (in [0, 1]: mctsep's outcome
reward r_o is WebShop's score at purchase), ``won`` = it is exactly 1.0 (WebShop's success).
An episode also ends after ``max_steps`` actions (WebShop's baselines: 15), with reward 0
unless that last action bought. Every action counts, invalid ones included.

Deviations from WebAgentTextEnv, and why:

* ``search[...]`` is accepted only on the search page (where WebShop's page has a search bar).
  WebAgentTextEnv.step itself never checks the bar and would search from any page; WebShop's
  own agents (``baseline_models/env.py``) offer search only where ``has_search_bar``, and so
  does this env. ``click[search]`` is never valid, as in WebShop.
* A results list is computed once per search and kept in the state; WebShop re-runs the same
  deterministic search on every page turn and return to the results, which gives the same list,
  except for ``<r>`` (a random sample), which WebShop redraws from the unseeded global random
  each time and this env draws once, from a generator seeded by the task and step number.
* ``<c>`` with no category, which raises an IndexError in WebShop, is an invalid action here.
* After the purchase the episode is over (WebShop would let a session go on from the done page).

One engine, catalogue, goal list and search index per data folder per process (``world``), so
many env instances cost almost nothing; the search index is built on the first search.
"""

from __future__ import annotations

import dataclasses
import functools
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, cast

from mctsep.core.errors import EnvError
from mctsep.core.types import PROGRESS_NONE, Snapshot, Step, Task
from mctsep.envs.webshop.actions import SEARCH_FORM, parse_action, search_action
from mctsep.envs.webshop.expert import expert_plan
from mctsep.envs.webshop.goals import Goal, load_goals, parse_task_id
from mctsep.envs.webshop.layout import DOCUMENTS, data_root
from mctsep.envs.webshop.pages import (
    DONE,
    ITEM,
    OBSERVATION_MODES,
    RESULTS,
    SEARCH,
    SUB,
    SUB_PAGES,
    Clickable,
    Mode,
    PageState,
    View,
    clickables,
    has_search_bar,
    page_name,
    render,
    url,
)
from mctsep.envs.webshop.products import Catalog, load_catalog

SEARCH_RETURN_N = 50  # engine.SEARCH_RETURN_N
DEFAULT_MAX_STEPS = 15
_SUB_BY_NAME = {name.lower(): name for name in SUB_PAGES}


class World:
    """Everything shared by the engines of one data folder: catalogue, goals, search index."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.catalog: Catalog = load_catalog(root)
        self._search: Any = None

    def goals(self, goal_set: str) -> list[Goal]:
        return load_goals(self.root, goal_set)

    @property
    def search_engine(self) -> Any:
        if self._search is None:
            from mctsep.envs.webshop.search import SearchEngine

            path = self.root / DOCUMENTS
            try:
                self._search = SearchEngine.from_documents(path)
            except (OSError, ValueError) as exc:
                raise EnvError(f"corrupt WebShop search documents {path} ({exc}); restore the "
                               f"file from WebShop's data set-up") from None
        return self._search

    def top_n(self, keywords: tuple[str, ...], seed: str) -> tuple[str, ...] | None:
        """``get_top_n_product_from_keywords`` as ASINs; None where WebShop would raise."""
        products = self.catalog.products
        head = keywords[0]
        if head == "<r>":
            picked = random.Random(seed).sample(products, k=SEARCH_RETURN_N)
            return tuple(p["asin"] for p in picked)
        if head == "<a>":
            asins = self.catalog.attribute_to_asins.get(" ".join(keywords[1:]).strip(), ())
            return tuple(p["asin"] for p in products if p["asin"] in asins)
        if head == "<c>":
            if len(keywords) < 2:
                return None
            category = keywords[1].strip()
            return tuple(p["asin"] for p in products if p["category"] == category)
        if head == "<q>":
            query = " ".join(keywords[1:]).strip()
            return tuple(p["asin"] for p in products if p["query"] == query)
        hits = self.search_engine.search(" ".join(keywords), k=SEARCH_RETURN_N)
        return tuple(a for a in hits if a in self.catalog.by_asin)


def world(data_path: str | Path | None = None) -> World:
    """The shared ``World`` of a WebShop folder (``data_path``, else ``$WEBSHOP_DATA``)."""
    return _world(data_root(data_path).resolve())


@functools.lru_cache(maxsize=8)
def _world(root: Path) -> World:
    return World(root)


class Outcome(NamedTuple):
    state: PageState
    reward: float | None  # the purchase's score when this action bought, else None


def transition(w: World, goal: Goal, view: View, state: PageState, action: str,
               seed: str = "") -> Outcome | None:
    """One WebShop step from ``state``: the next state, or None when the action is invalid
    (WebShop then changes nothing). ``seed`` seeds ``<r>`` searches only."""
    if state.kind == DONE:
        return None
    name, arg = parse_action(action)
    if arg is not None:
        arg = arg.lower()
    if name == "search" and arg is not None and arg != "" and has_search_bar(state):
        results = w.top_n(tuple(arg.split(" ")), seed)
        if results is None:
            return None
        return Outcome(_results(state, tuple(arg.split(" ")), 1, results), None)
    if name == "click" and arg is not None and arg != "search":
        table = clickables(state, view)
        if arg in table:
            return _click(w, goal, view, state, arg, table[arg])
    return None


def _results(state: PageState, keywords: tuple[str, ...] | None, page: int,
             results: tuple[str, ...]) -> PageState:
    # search_results: keywords and page set, asin and options reset, visited kept
    return PageState(kind=RESULTS, keywords=keywords, page=page, results=results,
                     visited=state.visited)


def _click(w: World, goal: Goal, view: View, state: PageState, name: str,
           clickable: Clickable) -> Outcome | None:
    if name == "buy now":
        if state.asin is None:
            return None
        from mctsep.envs.webshop.reward import goal_reward

        asin = state.asin
        price = w.catalog.prices.get(asin)
        reward = float(goal_reward(w.catalog.by_asin[asin], goal, price, state.options_dict()))
        done = dataclasses.replace(state, kind=DONE, sub_page=None, reward=reward)
        return Outcome(done, reward)
    if name == "back to search":
        return Outcome(PageState(), None)  # index(): the session is reset
    current = page_name(url(state, view))
    page = state.page or 0
    if name == "next >" and current == "search_results":
        return Outcome(_results(state, state.keywords, page + 1, state.results), None)
    if name == "< prev" and current == "search_results":
        return Outcome(_results(state, state.keywords, page - 1, state.results), None)
    if name == "< prev" and current == "item_sub_page":
        return _item(state, clickable, name)
    if name == "< prev" and current == "item_page":
        return Outcome(_results(state, state.keywords, page, state.results), None)
    if name in _SUB_BY_NAME:
        if state.asin is None:
            return None
        return Outcome(dataclasses.replace(state, kind=SUB, sub_page=_SUB_BY_NAME[name]), None)
    return _item(state, clickable, name)


def _item(state: PageState, clickable: Clickable, name: str) -> Outcome | None:
    """``item_page``: a product link opens the product, an option radio selects its value."""
    asin, options, visited = state.asin, state.options, state.visited
    if clickable.kind == "link":
        asin = name.upper()
        visited = visited | {asin}
    elif clickable.kind == "option":
        options = state.with_option(clickable.target.lower(), name)
    if asin is None:
        return None  # WebShop would fail looking up a product of None
    return Outcome(dataclasses.replace(state, kind=ITEM, asin=asin, options=options,
                                       visited=visited, sub_page=None), None)


BUY_NOW = "click[buy now]"


@dataclass(frozen=True, slots=True)
class _Fast:
    """A snapshot's exact state: the page, the step count, whether the episode ended."""

    root: Path
    state: PageState
    steps: int
    done: bool


class WebShopEnv:
    """WebShop's text env (``envs.base.Env``) on the small set, offline.

    ``observation_mode``: ``"text"`` (visible texts joined by `` [SEP] ``) or ``"text_rich"``
    (``[button] ... [button_]`` markup, as WebShop's baselines read it). ``show_attrs`` adds
    WebShop's optional Attributes button (off in WebShop's text env by default).
    """

    def __init__(self, max_steps: int = DEFAULT_MAX_STEPS, data_path: str | Path | None = None,
                 observation_mode: str = "text", show_attrs: bool = False) -> None:
        if observation_mode not in OBSERVATION_MODES:
            raise EnvError(f"unknown WebShop observation mode '{observation_mode}': choose one "
                           f"of {', '.join(OBSERVATION_MODES)}")
        if max_steps < 1:
            raise EnvError(f"max_steps must be at least 1, got {max_steps}")
        self.max_steps = max_steps
        self.observation_mode = observation_mode
        self.show_attrs = show_attrs
        self.world = world(data_path)
        self._task: Task | None = None
        self._goal: Goal | None = None
        self._view: View | None = None
        self._state = PageState()
        self._actions: list[str] = []
        self._steps = 0
        self._done = False

    # -- protocol --------------------------------------------------------------------------

    def reset(self, task: Task) -> str:
        self._begin(task)
        return self.observation()

    def step(self, action: str) -> Step:
        if self._task is None:
            raise RuntimeError("step() before reset(): call reset(task) first")
        if self._done:
            raise RuntimeError("step() after the episode ended: call reset(task) or restore()")
        outcome = transition(self.world, self._require_goal(), self._require_view(), self._state,
                             action, seed=f"{self._task.id}#{self._steps}")
        self._actions.append(action)
        self._steps += 1
        reward = 0.0
        bought = False
        if outcome is not None:
            self._state = outcome.state
            if outcome.reward is not None:
                reward, bought = outcome.reward, True
        self._done = bought or self._steps >= self.max_steps
        progress = reward if bought else PROGRESS_NONE
        return Step(self.observation(), reward, self._done, bought and reward == 1.0, progress)

    def actions(self) -> list[str]:
        """The admissible actions: on the search page the goal's instruction as the query
        (``search_bar`` tells the search layer it may add its own), elsewhere every clickable
        as ``click[<text>]`` in page order; none once the episode is over."""
        if self._task is None:
            raise RuntimeError("actions() before reset(): call reset(task) first")
        if self._done:
            return []
        if has_search_bar(self._state):
            return [search_action(self._require_view().instruction_text)]
        return click_actions(self._state, self._require_view())

    def idle_actions(self) -> list[str]:
        """``envs.base.IdleActions``: the clicks whose next page state is this one (an option
        value already selected), found by running WebShop's transition on the plain-data page
        state; a search is never idle (it draws a new results page), nor Buy Now (it ends the
        episode; skipped before its reward is computed)."""
        if self._done or has_search_bar(self._state):
            return []
        goal, view = self._require_goal(), self._require_view()
        idle = []
        for action in self.actions():
            if action == BUY_NOW:
                continue
            outcome = transition(self.world, goal, view, self._state, action)
            if outcome is not None and outcome.reward is None and outcome.state == self._state:
                idle.append(action)
        return idle

    def search_bar(self) -> bool:
        """True where ``search[<any keywords>]`` is admissible (the search page)."""
        return self._task is not None and not self._done and has_search_bar(self._state)

    def free_text(self) -> str | None:
        """``envs.base.FreeText``: ``"search[{}]"`` where any search is admissible, else None."""
        return SEARCH_FORM if self.search_bar() else None

    def snapshot(self) -> Snapshot:
        if self._task is None:
            raise RuntimeError("snapshot() before reset(): call reset(task) first")
        fast = _Fast(self.world.root, self._state, self._steps, self._done)
        return Snapshot(self._task, tuple(self._actions), fast)

    def restore(self, snapshot: Snapshot) -> None:
        fast = snapshot.payload
        if isinstance(fast, _Fast) and fast.root == self.world.root:
            if self._task != snapshot.task:
                self._begin(snapshot.task)
            self._state, self._steps, self._done = fast.state, fast.steps, fast.done
            self._actions = list(snapshot.actions)
        else:
            self.replay(snapshot.task, snapshot.actions)

    def expert(self) -> list[str] | None:
        if self._task is None:
            return None
        w, goal, view = self.world, self._require_goal(), self._require_view()

        def play(state: PageState, action: str) -> PageState | None:
            outcome = transition(w, goal, view, state, action)
            return None if outcome is None else outcome.state

        return expert_plan(goal, view, w.catalog.by_asin.get(goal["asin"]), play,
                           self.max_steps)

    # -- extras ----------------------------------------------------------------------------

    def replay(self, task: Task, actions: tuple[str, ...] | list[str]) -> None:
        """The slow, always-correct path: reset and re-issue every action."""
        self.reset(task)
        for action in actions:
            self.step(action)

    def observation(self) -> str:
        return render(self._state, self._require_view(), cast(Mode, self.observation_mode))

    @property
    def task(self) -> Task | None:
        return self._task

    @property
    def goal(self) -> Goal | None:
        """WebShop's goal dict of the current task (asin, attributes, goal_options, ...)."""
        return self._goal

    @property
    def page(self) -> PageState:
        return self._state

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def done(self) -> bool:
        return self._done

    # -- internals -------------------------------------------------------------------------

    def _begin(self, task: Task) -> None:
        goal_set, index = parse_task_id(task.id)
        goals = self.world.goals(goal_set)
        if index >= len(goals):
            raise EnvError(f"WebShop task {task.id}: there are only {len(goals)} {goal_set} goals "
                           f"under {self.world.root}; list tasks with WebShopTasks")
        goal = goals[index]
        if goal["instruction_text"] != task.goal:
            raise EnvError(
                f"WebShop task {task.id} was written for other data or seeds: its goal "
                f"'{task.goal}' is '{goal['instruction_text']}' here; list the tasks of "
                f"{self.world.root} with WebShopTasks again"
            )
        self._task = task
        self._goal = goal
        self._view = View(goal["instruction_text"], self.world.catalog.by_asin,
                          show_attrs=self.show_attrs, session_id=str(index))
        self._state = PageState()
        self._actions = []
        self._steps = 0
        self._done = False

    def _require_goal(self) -> Goal:
        assert self._goal is not None
        return self._goal

    def _require_view(self) -> View:
        assert self._view is not None
        return self._view


def click_actions(state: PageState, view: View) -> list[str]:
    """Every clickable of the page as ``click[<text>]``, page order, those WebShop can parse."""
    out = []
    for text in clickables(state, view):
        action = f"click[{text}]"
        if text != "search" and parse_action(action) == ("click", text) and text.lower() == text:
            out.append(action)
    return out


__all__ = [
    "DEFAULT_MAX_STEPS",
    "SEARCH",
    "SEARCH_FORM",
    "Outcome",
    "WebShopEnv",
    "World",
    "click_actions",
    "parse_action",
    "search_action",
    "transition",
    "world",
]
