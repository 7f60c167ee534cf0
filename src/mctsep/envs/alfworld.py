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
import json
import os
import re
from collections import Counter, defaultdict
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from mctsep.envs.base import (
    PROGRESS_DONE,
    PROGRESS_NONE,
    PROGRESS_PARTIAL,
    EnvError,
    Snapshot,
    Step,
    Task,
)

GAMES_DIR = "json_2.1.1"
KNOWN_SPLITS = ("train", "valid_train", "valid_seen", "valid_unseen")
GENERATED_PREFIX = "generated:"

# ALFWorld folder prefix -> the paper's column names (Tables 1-2), in the paper's column order.
TASK_TYPES: dict[str, str] = {
    "pick_and_place_simple": "Pick&Place",
    "pick_clean_then_place_in_recep": "Clean&Place",
    "pick_heat_then_place_in_recep": "Heat&Place",
    "pick_cool_then_place_in_recep": "Cool&Place",
    "look_at_obj_in_light": "Look-in-Light",
    "pick_two_obj_and_place": "Pick-2&Place",
}
PAPER_TASK_TYPES: tuple[str, ...] = tuple(TASK_TYPES.values())

_GOAL_RE = re.compile(r'"Your task is to: ([^"]*?)\.?"')
_TASK_LINE = "Your task is to: "


def data_root(data_path: str | Path | None = None) -> Path:
    """The ALFWorld data folder: the argument, else $ALFWORLD_DATA; errors name the fix."""
    raw = data_path if data_path is not None else os.environ.get("ALFWORLD_DATA")
    if not raw:
        raise EnvError(
            "ALFWORLD_DATA is not set: point it at the folder that holds json_2.1.1/ "
            "(e.g. `mctsep data unpack ../shared/alfworld ~/.cache/mctsep/alfworld` then "
            "`export ALFWORLD_DATA=~/.cache/mctsep/alfworld`)"
        )
    root = Path(raw).expanduser()
    if not (root / GAMES_DIR).is_dir():
        raise EnvError(
            f"{root} has no {GAMES_DIR}/ folder: ALFWORLD_DATA must point at the folder that "
            f"contains {GAMES_DIR}/<split>/ (unpack the ALFWorld archives there)"
        )
    return root


def task_type_of(folder_name: str) -> str:
    prefix = folder_name.split("-", 1)[0]
    try:
        return TASK_TYPES[prefix]
    except KeyError:
        raise EnvError(
            f"unknown ALFWorld task folder '{folder_name}': expected a name starting with one "
            f"of {', '.join(TASK_TYPES)}"
        ) from None


def read_game_file(path: Path) -> dict[str, Any]:
    """Parse a ``game.tw-pddl`` file, with an error that names the file when it is broken."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise EnvError(f"game file not found: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise EnvError(
            f"corrupt game file {path}: not valid JSON ({exc}); re-unpack the ALFWorld archive"
        ) from None
    missing = [k for k in ("pddl_domain", "grammar", "pddl_problem") if k not in data]
    if not isinstance(data, dict) or missing:
        raise EnvError(
            f"corrupt game file {path}: missing {', '.join(missing) or 'content'}; "
            "re-unpack the ALFWorld archive"
        )
    return data


def goal_of(game: dict[str, Any], where: str) -> str:
    match = _GOAL_RE.search(game["grammar"])
    if not match:
        raise EnvError(f"corrupt game file {where}: its grammar has no 'Your task is to:' line")
    return match.group(1)


class AlfworldTasks:
    """The games of ``$ALFWORLD_DATA/json_2.1.1/<split>/``, solvable ones only, in sorted order.

    Like ALFWorld's own loader it skips games not marked solvable and the 'movable' / 'Sliced'
    variants, so the counts match the benchmark's (140 valid_seen, 200 valid_train).
    """

    def __init__(self, data_path: str | Path | None = None) -> None:
        self.root = data_root(data_path)
        self._cache: dict[str, list[Task]] = {}

    def splits(self) -> list[str]:
        base = self.root / GAMES_DIR
        return [s for s in KNOWN_SPLITS if (base / s).is_dir()]

    def tasks(self, split: str) -> list[Task]:
        if split not in self._cache:
            self._cache[split] = self._scan(split)
        return list(self._cache[split])

    def _scan(self, split: str) -> list[Task]:
        folder = self.root / GAMES_DIR / split
        if split not in KNOWN_SPLITS or not folder.is_dir():
            have = ", ".join(self.splits()) or "none"
            raise EnvError(
                f"no ALFWorld split '{split}' under {self.root / GAMES_DIR} (available: {have}); "
                f"choose one of {', '.join(KNOWN_SPLITS)}"
            )
        tasks = []
        for path in sorted(folder.glob("*/*/game.tw-pddl")):
            task_folder = path.parent.parent.name
            if "movable" in task_folder or "Sliced" in task_folder:
                continue
            game = read_game_file(path)
            if not game.get("solvable", False):
                continue
            rel = path.relative_to(self.root).as_posix()
            tasks.append(
                Task(
                    id=rel,
                    goal=goal_of(game, str(path)),
                    task_type=task_type_of(task_folder),
                    source=str(path),
                )
            )
        return tasks


# --- progress: the paper's partial-completion reward, read off the PDDL goal -------------------


@dataclass(frozen=True, slots=True)
class GoalSpec:
    """What the goal asks for, in the lower-case names the engine's facts use."""

    kind: str  # one of TASK_TYPES' keys
    object_type: str  # e.g. "appletype"
    receptacle_type: str | None  # e.g. "diningtabletype"; None for look tasks
    transform: str | None  # "isclean" / "ishot" / "iscool"


_TRANSFORMS = {"iscool": "pick_cool", "ishot": "pick_heat", "isclean": "pick_clean"}


def parse_goal(pddl_problem: str) -> GoalSpec:
    goal = pddl_problem[pddl_problem.find("(:goal") :].lower()
    obj_types = re.findall(r"\(objecttype \?\w+ (\w+)\)", goal)
    recep_types = re.findall(r"\(receptacletype \?\w+ (\w+)\)", goal)
    transform = next((t for t in _TRANSFORMS if f"({t} " in goal), None)
    if "(istoggled" in goal:
        # look_at_obj_in_light: objectType constraints name the lamp and the object to hold.
        held = re.search(r"\(objecttype \?(\w+) (\w+)\)\s*\(holds", goal)
        target = held.group(2) if held else obj_types[-1]
        return GoalSpec("look_at_obj_in_light", target, None, None)
    if not obj_types or not recep_types:
        raise EnvError("unsupported PDDL goal: no objectType / receptacleType constraint found")
    if transform:
        kind = f"{_TRANSFORMS[transform]}_then_place_in_recep"
    elif len(obj_types) >= 2 and "(not (= " in goal:
        kind = "pick_two_obj_and_place"
    else:
        kind = "pick_and_place_simple"
    return GoalSpec(kind, obj_types[0], recep_types[0], transform)


def progress_of(facts: list[Any], goal: GoalSpec, won: bool) -> float:
    """r_o: 1 when won; 0.5 when a goal condition short of the whole goal holds; else 0.

    Partial means, per task type:
    - Pick&Place: an object of the target type is held.
    - Clean/Heat/Cool&Place: an object of the target type is held, or already has the required
      property (clean / hot / cool) wherever it is.
    - Pick-2&Place: an object of the target type is held, or one already lies in a receptacle of
      the target type.
    - Look-in-Light: an object of the target type is held (the lamp is the other condition).
    """
    if won:
        return PROGRESS_DONE
    types: dict[str, str] = {}
    held: set[str] = set()
    flagged: set[str] = set()
    inside: list[tuple[str, str]] = []
    for fact in facts:
        name = fact.name
        args = [v.name for v in fact.arguments]
        if name in ("objecttype", "receptacletype"):
            types[args[0]] = args[1]
        elif name == "holds":
            held.add(args[1])
        elif name == goal.transform:
            flagged.add(args[0])
        elif name == "inreceptacle":
            inside.append((args[0], args[1]))
    targets = {o for o, t in types.items() if t == goal.object_type}
    if targets & held:
        return PROGRESS_PARTIAL
    if goal.transform and targets & flagged:
        return PROGRESS_PARTIAL
    if goal.kind == "pick_two_obj_and_place" and any(
        o in targets and types.get(r) == goal.receptacle_type for o, r in inside
    ):
        return PROGRESS_PARTIAL
    return PROGRESS_NONE


# --- the environment ---------------------------------------------------------------------------


@cache
def _generated_game(seed: int) -> dict[str, Any]:
    from mctsep.envs.generated import game_data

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

        from mctsep.envs import engine_speedups

        engine_speedups.install()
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
        (``mctsep.label_audit``). It is ALFWorld's own planner expert (``policy_commands``),
        asked for the length only. None: no plan exists (the goal became unreachable).
        """
        if self._task is None:
            raise RuntimeError("planner_steps() before reset(): call reset(task) first")
        if self._won:
            return 0
        plan = self._pddl._pddl_state.replan(self._pddl._entity_infos)
        return len(plan) if plan else None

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
