"""A scene as ALFWorld's ``game.tw-pddl``: PDDL problem, grammar with the task, expert plan.

The domain, the grammar and the goal library are read from the installed alfworld package's
files, never imported: importing ``alfworld`` runs ``alfworld.info``, which creates a cache
folder and writes ``ALFWORLD_DATA`` into the environment, and the real-game adapter reads that
variable to tell "no data set" from "data set here".
"""

from __future__ import annotations

import importlib.util
import runpy
from collections import Counter
from functools import lru_cache
from operator import attrgetter
from pathlib import Path
from typing import Any

from mctsep.envs.alfworld.generated import catalog as cat
from mctsep.envs.alfworld.generated.scene import Scene, Spec, Thing
from mctsep.envs.base import EnvError

# Constants the domain's actions name (CleanObject, HeatObject, CoolObject, SliceObject): the
# problem must declare them even when no instance exists, or translation fails.
_DOMAIN_OTYPES = ("ButterKnife", "Knife", "Sink")
_DOMAIN_RTYPES = ("Fridge", "Microwave", "SinkBasin")
_INDENT = "        "
_by_id = attrgetter("id")


@lru_cache(maxsize=1)
def _alfworld_dir() -> Path:
    spec = importlib.util.find_spec("alfworld")
    if spec is None or not spec.submodule_search_locations:
        raise EnvError("generated ALFWorld games need the alfworld package: pip install -e .")
    return Path(list(spec.submodule_search_locations)[0])


@lru_cache(maxsize=1)
def domain_text() -> str:
    return (_alfworld_dir() / "data" / "alfred.pddl").read_text()


@lru_cache(maxsize=1)
def grammar_text() -> str:
    return (_alfworld_dir() / "data" / "alfred.twl2").read_text()


@lru_cache(maxsize=1)
def goal_library() -> dict[str, dict[str, Any]]:
    """``alfworld.gen.goal_library.gdict``, run as a plain file (it imports nothing)."""
    return runpy.run_path(str(_alfworld_dir() / "gen" / "goal_library.py"))["gdict"]


def goal_text(spec: Spec) -> str:
    """The templated task description, as ``alfworld.agents.utils.misc`` writes it."""
    template = goal_library()[spec.task_type]["templates"][spec.template]
    return template.format(obj=spec.obj.lower(), recep=spec.recep.lower(),
                           toggle=spec.toggle.lower(), mrecep="")


def goal_pddl(spec: Spec) -> str:
    pddl = goal_library()[spec.task_type]["pddl"].replace("#", "-")
    return pddl.format(obj=spec.obj, recep=spec.recep, toggle=spec.toggle)


# --- names the engine will print --------------------------------------------------------------


def display_names(ids: list[str]) -> dict[str, str]:
    """What ``AlfredDemangler`` (shuffle=False) calls each entity, e.g. ``"cabinet 3"``.

    The PDDL parser lowercases ids; the demangler sorts them, strips coordinates, adds
    "basin" to sink and bathtub basins, and numbers each name from the highest down in
    sorted order. Expert plans are written in these names, so this mirrors it exactly (the
    tests play every plan on the real engine).
    """
    lowered = sorted(i.lower() for i in ids)
    bases = {i: _base_name(i) for i in lowered}
    numbers = {name: list(range(1, n + 1)) for name, n in Counter(bases.values()).items()}
    by_lower = {i: f"{bases[i]} {numbers[bases[i]].pop()}" for i in lowered}
    return {i: by_lower[i.lower()] for i in ids}


def _base_name(lowered_id: str) -> str:
    name = lowered_id.split("_bar_", 1)[0]
    return name + "basin" if "basin" in lowered_id else name


# --- the PDDL problem ------------------------------------------------------------------------


def _otypes(scene: Scene) -> list[str]:
    return sorted({t.otype for t in scene.things} | set(_DOMAIN_OTYPES) | {scene.spec.obj})


def _rtypes(scene: Scene) -> list[str]:
    return sorted({r.rtype for r in scene.receptacles} | set(_DOMAIN_RTYPES))


def _objects_block(scene: Scene) -> str:
    lines = ["agent1 - agent"]
    lines += [f"{_INDENT}{t}Type - otype" for t in _otypes(scene)]
    lines += [f"{_INDENT}{t}Type - rtype" for t in _rtypes(scene)]
    lines.append("")
    lines += [f"{_INDENT}{t.id} - object" for t in sorted(scene.things, key=_by_id)]
    lines += [f"{_INDENT}{r.id} - receptacle" for r in sorted(scene.receptacles, key=_by_id)]
    locations = sorted({r.location for r in scene.receptacles} | {scene.agent_location})
    lines += [f"{_INDENT}{loc} - location" for loc in locations]
    return "\n".join(lines)


def _traits(thing: Thing) -> list[str]:
    if thing.otype in ("DeskLamp", "FloorLamp"):
        return ["toggleable"]
    return ["pickupable", *cat.TRAITS.get(thing.otype, ())]


def _facts(scene: Scene) -> list[str]:
    """The init facts, grouped in the order real problems list them."""
    things = sorted(scene.things, key=_by_id)
    recs = sorted(scene.receptacles, key=_by_id)
    present = {t.otype for t in things}
    facts = [f"(receptacleType {r.id} {r.rtype}Type)" for r in recs]
    facts += [f"(objectType {t.id} {t.otype}Type)" for t in things]
    facts += [f"(canContain {rt}Type {ot}Type)" for rt in sorted({r.rtype for r in recs})
              for ot in sorted(present) if cat.can_hold(rt, ot)]
    for trait in ("pickupable", "isReceptacleObject", "cleanable", "heatable", "coolable",
                  "toggleable", "sliceable"):
        facts += [f"({trait} {t.id})" for t in things if trait in _traits(t)]
    facts += [f"(openable {r.id})" for r in recs if r.openable]
    facts.append(f"(atLocation agent1 {scene.agent_location})")
    fridges = {r.id for r in recs if r.rtype == "Fridge"}
    facts += [f"(isCool {t.id})" for t in things if _cold(scene, t, fridges)]
    facts += [f"(inReceptacle {t.id} {t.receptacle})" for t in things if t.receptacle]
    facts += [f"(receptacleAtLocation {r.id} {r.location})" for r in recs]
    facts += [f"(objectAtLocation {t.id} {t.location})" for t in things]
    return facts


def _cold(scene: Scene, thing: Thing, fridges: set[str]) -> bool:
    """Real fridges sometimes start with their coolable contents already cold."""
    return scene.cool_in_fridge and thing.receptacle in fridges and "coolable" in _traits(thing)


def problem_text(scene: Scene) -> str:
    facts = "\n".join(_INDENT + f for f in _facts(scene))
    return (
        f"\n(define (problem plan_generated_{scene.spec.seed})\n(:domain alfred)\n(:objects\n"
        f"{_objects_block(scene)}\n{_INDENT})\n    \n\n(:init\n\n\n{facts}\n{_INDENT})\n    \n"
        f"{goal_pddl(scene.spec)}"
    )


# --- the expert plan -------------------------------------------------------------------------


class _Plan:
    """Builds a walkthrough step by step, tracking where the agent is and what is open."""

    def __init__(self, scene: Scene) -> None:
        ids = [t.id for t in scene.things] + [r.id for r in scene.receptacles]
        self.names = display_names(ids)
        self.recs = {r.id: r for r in scene.receptacles}
        self.host = {t.id: t.receptacle for t in scene.things}
        self.at: str | None = None
        self.opened: set[str] = set()
        self.steps: list[str] = []

    def go(self, rid: str) -> None:
        if self.at != rid:
            self.steps.append(f"go to {self.names[rid]}")
            self.at = rid

    def reach(self, rid: str) -> None:
        """Go to a receptacle and open it if it has a door, so its inside is in reach."""
        self.go(rid)
        if self.recs[rid].openable and rid not in self.opened:
            self.steps.append(f"open {self.names[rid]}")
            self.opened.add(rid)

    def take(self, oid: str) -> None:
        rid = self.host[oid]
        assert rid is not None, oid
        self.reach(rid)
        self.steps.append(f"take {self.names[oid]} from {self.names[rid]}")

    def put(self, oid: str, rid: str) -> None:
        self.reach(rid)
        self.steps.append(f"move {self.names[oid]} to {self.names[rid]}")

    def apply(self, verb: str, oid: str, rtype: str) -> None:
        """clean/heat/cool with the first appliance of ``rtype`` (no need to open it)."""
        rid = next(r for r in self.recs.values() if r.rtype == rtype).id
        self.go(rid)
        self.steps.append(f"{verb} {self.names[oid]} with {self.names[rid]}")

    def use(self, oid: str) -> None:
        rid = self.host[oid]
        assert rid is not None, oid
        self.go(rid)
        self.steps.append(f"use {self.names[oid]}")


def walkthrough(scene: Scene) -> list[str]:
    """The expert plan, built from the scene rather than searched for."""
    plan = _Plan(scene)
    task, target = scene.spec.task_type, scene.targets[0]
    if task == "look_at_obj_in_light":
        assert scene.lamp is not None
        if plan.host[target] == plan.host[scene.lamp]:
            plan.use(scene.lamp)  # ALFWorld's own order when both share a table
            plan.take(target)
        else:
            plan.take(target)
            plan.use(scene.lamp)
        return plan.steps
    assert scene.goal_receptacle is not None
    count = 2 if task == "pick_two_obj_and_place" else 1
    for oid in scene.targets[:count]:
        plan.take(oid)
        if task in cat.TRANSFORMS:
            verb, _, appliance = cat.TRANSFORMS[task]
            plan.apply(verb, oid, appliance)
        plan.put(oid, scene.goal_receptacle)
    return plan.steps


def grammar_with_task(spec: Spec) -> str:
    """``alfworld.agents.utils.misc.add_task_to_grammar`` with the templated description."""
    return grammar_text().replace("UNKNOWN GOAL", goal_text(spec))
