"""ALFWorld text tasks on the real engine: textworld's PddlEnv with ALFWorld's own wrappers.

The engine has no copy(); a fresh reset re-translates the PDDL problem (1-2 s). Search needs to
return to earlier states thousands of times, so ``snapshot`` captures fast-downward's state id
(``get_state_id`` / ``set_state_id`` of the planner library that PddlEnv drives) together with the
Python-side facts and the last game state, and ``restore`` puts them back in microseconds. Reset +
replay of the action prefix stays as the verified fallback (tests/envs/test_alfworld_snapshot.py
proves both paths give identical observations, admissible commands and won flags).
"""

from __future__ import annotations

import ctypes
import itertools
import os
from collections import Counter, defaultdict
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from mctsep.core.errors import EnvError
from mctsep.core.types import PROGRESS_NONE, Snapshot, Step, Task
from mctsep.envs.alfworld.progress import GoalSpec, parse_goal, progress_of
from mctsep.envs.alfworld.tasks import GENERATED_PREFIX, read_game_file


@cache
def _generated_game(seed: int) -> dict[str, Any]:
    from mctsep.envs.alfworld.generated import game_data

    return game_data(seed)


def load_game(task: Task) -> dict[str, Any]:
    if task.source.startswith(GENERATED_PREFIX):
        return _generated_game(int(task.source[len(GENERATED_PREFIX) :]))
    return read_game_file(Path(task.source))


@dataclass(frozen=True, slots=True)
class _FastState:
    """Everything PddlEnv keeps between steps, captured so a restore needs no re-translation."""

    owner: int  # id of the AlfworldEnv + reset epoch that registered ``state_id``
    state_id: int
    facts: dict
    vars_by_name: dict
    vars_by_type: dict
    var_counts: Counter
    operators: dict
    game_state: Any
    last_action: Any
    moves: int
    steps: int
    won: bool
    progress: float


def _copy_facts(state: Any) -> tuple[dict, dict, dict, Counter]:
    # Mirrors textworld.logic.State.copy(), which cannot be used as is: it builds a plain State,
    # not the PddlState that PddlEnv needs, so we copy its four index structures instead.
    facts = defaultdict(set, {k: set(v) for k, v in state._facts.items()})
    by_type = defaultdict(set, {k: set(v) for k, v in state._vars_by_type.items()})
    return facts, dict(state._vars_by_name), by_type, Counter(state._var_counts)


_epochs = itertools.count()


def _alfworld_wrappers() -> tuple[type, type]:
    """ALFWorld's own demangler and infos wrappers, imported without its side effect.

    Importing ``alfworld`` sets ALFWORLD_DATA to ~/.cache/alfworld when it is unset, which would
    turn a later "ALFWORLD_DATA is not set" into a misleading "has no json_2.1.1/" error.
    """
    before = os.environ.get("ALFWORLD_DATA")
    from alfworld.agents.environment.alfred_tw_env import AlfredDemangler, AlfredInfos

    if before is None:
        os.environ.pop("ALFWORLD_DATA", None)
    return AlfredDemangler, AlfredInfos


class AlfworldEnv:
    """One real ALFWorld engine behind the Env protocol (``envs.base``).

    ``max_steps`` caps an episode (ALFWorld evaluations use 50): the step that reaches it returns
    done. Steps count every command issued, including ones that change nothing.
    """

    def __init__(self, max_steps: int = 50) -> None:
        import textworld
        from textworld.envs.pddl import PddlEnv

        AlfredDemangler, AlfredInfos = _alfworld_wrappers()

        from mctsep.envs.alfworld import speedups

        speedups.install()
        self.max_steps = max_steps
        infos = textworld.EnvInfos(won=True, admissible_commands=True, extras=["gamefile"])
        self._pddl = PddlEnv(infos)
        self._env = AlfredInfos(AlfredDemangler(self._pddl, shuffle=False))
        lib = self._pddl.downward_lib
        lib.get_state_id.argtypes = []
        lib.get_state_id.restype = ctypes.c_int
        lib.set_state_id.argtypes = [ctypes.c_int]
        lib.set_state_id.restype = None
        self._lib = lib
        self._task: Task | None = None
        self._game: dict[str, Any] | None = None
        self._goal: GoalSpec | None = None
        self._epoch = -1
        self._root: _FastState | None = None
        self._actions: list[str] = []
        self._steps = 0
        self._won = False
        self._progress = PROGRESS_NONE
        self.hard_resets = 0  # how often the engine re-translated a problem (cost accounting)

    # -- protocol --------------------------------------------------------------------------

    def reset(self, task: Task) -> str:
        """Start ``task``. A task already loaded returns to its start through the fast path."""
        if self._task == task and self._root is not None:
            self._apply_fast(self._root)
            self._actions = []
        else:
            self._hard_reset(task)
        return self._pddl.state.feedback

    def step(self, action: str) -> Step:
        if self._task is None:
            raise RuntimeError("step() before reset(): call reset(task) first")
        if self._steps >= self.max_steps or self._won:
            raise RuntimeError("step() after the episode ended: call reset(task) or restore()")
        state, _, _ = self._env.step(action)
        self._actions.append(action)
        self._steps += 1
        self._won = bool(state["won"])
        assert self._goal is not None
        self._progress = progress_of(state["_facts"], self._goal, self._won)
        done = self._won or self._steps >= self.max_steps
        return Step(state.feedback, 1.0 if self._won else 0.0, done, self._won, self._progress)

    def actions(self) -> list[str]:
        if self._task is None:
            raise RuntimeError("actions() before reset(): call reset(task) first")
        return list(self._pddl.state["admissible_commands"])

    def snapshot(self) -> Snapshot:
        if self._task is None:
            raise RuntimeError("snapshot() before reset(): call reset(task) first")
        return Snapshot(self._task, tuple(self._actions), self._capture())

    def restore(self, snapshot: Snapshot) -> None:
        fast = snapshot.payload
        if (
            isinstance(fast, _FastState)
            and self._task == snapshot.task
            and fast.owner == self._epoch
        ):
            self._apply_fast(fast)
            self._actions = list(snapshot.actions)
        else:
            self.replay(snapshot.task, snapshot.actions)

    def expert(self) -> list[str] | None:
        if self._game is None:
            return None
        plan = self._game.get("walkthrough")
        return list(plan) if plan else None

    # -- extras ----------------------------------------------------------------------------

    @property
    def task(self) -> Task | None:
        return self._task

    @property
    def won(self) -> bool:
        return self._won

    @property
    def steps(self) -> int:
        return self._steps

    def planner_steps(self) -> int | None:
        """Length of the fast-downward plan from the current state to the goal (0 once won).

        Why: the planner sees the whole state (where every object is), so the plan's length is
        an oracle's value of a state, against which MCTS's preference labels can be checked
        (``mctsep.analysis.label_audit``). It is ALFWorld's own planner expert
        (``policy_commands``), asked for the length only. None: no plan exists (the goal
        became unreachable).
        """
        if self._task is None:
            raise RuntimeError("planner_steps() before reset(): call reset(task) first")
        if self._won:
            return 0
        plan = self._pddl._pddl_state.replan(self._pddl._entity_infos)
        return len(plan) if plan else None

    def steps_to_goal(self) -> int | None:
        """The ``envs.base.Oracle`` protocol: the planner's plan length (``planner_steps``)."""
        return self.planner_steps()

    def replay(self, task: Task, actions: tuple[str, ...] | list[str]) -> None:
        """The slow, always-correct path: re-translate the problem and re-issue every action."""
        self._hard_reset(task)
        for action in actions:
            self.step(action)

    # -- internals -------------------------------------------------------------------------

    def _hard_reset(self, task: Task) -> None:
        if self._task != task:
            game = load_game(task)
            try:
                self._env.load(game if task.source.startswith(GENERATED_PREFIX) else task.source)
            except Exception as exc:  # the engine raises bare Exceptions on bad PDDL
                raise EnvError(
                    f"corrupt game file {task.source}: the engine cannot load it ({exc}); "
                    "re-unpack the ALFWorld archive"
                ) from exc
            self._game = game
            self._goal = parse_goal(game["pddl_problem"])
            self._task = task
        self._env.reset()
        self.hard_resets += 1
        # The planner's state registry starts anew with each translation: ids from earlier
        # epochs would point at unrelated states, so snapshots carry their epoch.
        self._epoch = next(_epochs)
        self._actions = []
        self._steps = 0
        self._won = False
        self._progress = PROGRESS_NONE
        self._root = self._capture()

    def _capture(self) -> _FastState:
        ps = self._pddl._pddl_state
        facts, by_name, by_type, counts = _copy_facts(ps)
        return _FastState(
            owner=self._epoch,
            state_id=self._lib.get_state_id(),
            facts=facts,
            vars_by_name=by_name,
            vars_by_type=by_type,
            var_counts=counts,
            operators=dict(getattr(ps, "_operators", {})),
            game_state=self._pddl.state,
            last_action=self._pddl._last_action,
            moves=self._pddl._moves,
            steps=self._steps,
            won=self._won,
            progress=self._progress,
        )

    def _apply_fast(self, fast: _FastState) -> None:
        self._lib.set_state_id(fast.state_id)
        ps = self._pddl._pddl_state
        ps._facts = defaultdict(set, {k: set(v) for k, v in fast.facts.items()})
        ps._vars_by_name = dict(fast.vars_by_name)
        ps._vars_by_type = defaultdict(set, {k: set(v) for k, v in fast.vars_by_type.items()})
        ps._var_counts = Counter(fast.var_counts)
        ps._operators = dict(fast.operators)
        # GameState objects are never mutated after a step creates them, so sharing is safe.
        self._pddl.state = fast.game_state
        self._pddl._last_action = fast.last_action
        self._pddl._moves = fast.moves
        self._steps = fast.steps
        self._won = fast.won
        self._progress = fast.progress
