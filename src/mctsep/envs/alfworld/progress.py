"""The paper's partial-completion reward r_o, read off an ALFWorld game's PDDL goal and facts."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from mctsep.core.errors import EnvError
from mctsep.core.types import PROGRESS_DONE, PROGRESS_NONE, PROGRESS_PARTIAL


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


@dataclass(frozen=True, slots=True)
class _Arg:
    name: str


@dataclass(frozen=True, slots=True)
class InitFact:
    """A fact of a PDDL problem's :init section, shaped like the engine's facts."""

    name: str
    arguments: tuple[_Arg, ...]


_FACT = re.compile(r"\((\w+)((?: [\w.\-]+)+)\)")


def initial_facts(pddl_problem: str) -> list[InitFact]:
    """The facts of the problem's first state, read from its :init section (lower case, as the
    engine names them) without starting the engine."""
    start, end = pddl_problem.find("(:init"), pddl_problem.find("(:goal")
    if start < 0 or end < start:
        raise EnvError("unsupported PDDL problem: no (:init ...) before (:goal ...)")
    return [InitFact(m.group(1).lower(), tuple(_Arg(a.lower()) for a in m.group(2).split()))
            for m in _FACT.finditer(pddl_problem[start:end])]


def start_progress(pddl_problem: str) -> float:
    """r_o of a game's first state: 0 when the partial reward must be earned. (A Pick-2 game
    whose first object already lay in place would pay 0.5 for doing nothing; ALFWorld's
    generator never makes one, and ``mctsep envs check`` verifies it for a data set.)"""
    return progress_of(initial_facts(pddl_problem), parse_goal(pddl_problem), won=False)

