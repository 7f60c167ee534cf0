"""Sampling one small ALFRED-like room for a task: receptacles, objects, locations.

Everything is drawn from one ``random.Random`` in a fixed order over lists (never over sets,
whose order changes with PYTHONHASHSEED), so a seed always gives the same scene.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

from mctsep.envs.alfworld.generated import catalog as cat
from mctsep.envs.alfworld.generated.catalog import ReceptacleSlot

MIN_RECEPTACLES = 6
MAX_RECEPTACLES = 12
# How often the first instance of the task's object is put behind a door when one can hold it.
CLOSED_TARGET_CHANCE = 0.2
_HORIZONS = (-30, 0, 15, 30, 45, 60)


@dataclass(frozen=True, slots=True)
class Spec:
    """What a seed asks for; cheap to draw, so task lists need not build whole scenes."""

    seed: int
    task_type: str
    kind: str
    obj: str
    recep: str  # "" for the look task
    toggle: str  # "DeskLamp" for the look task, else ""
    template: int  # index into the goal library's templates for the task type


@dataclass(slots=True)
class Receptacle:
    id: str
    rtype: str
    location: str
    openable: bool


@dataclass(slots=True)
class Thing:
    """A placed object. ``receptacle`` is None for things standing on the floor (floor lamps)."""

    id: str
    otype: str
    location: str
    receptacle: str | None


@dataclass(slots=True)
class Scene:
    spec: Spec
    agent_location: str
    receptacles: list[Receptacle]
    things: list[Thing]
    targets: list[str]  # ids of the instances of spec.obj, the expert's choice first
    goal_receptacle: str | None  # the receptacle instance the expert puts things in
    lamp: str | None  # the desk lamp the expert switches on
    cool_in_fridge: bool = False
    ids: set[str] = field(default_factory=set)


# --- the task --------------------------------------------------------------------------------


def _feasible(task: str, kind: str, obj: str, recep: str) -> bool:
    """Whether a real-game (object, receptacle) pair can be staged in a room of this kind."""
    layout = {s.rtype for s in cat.LAYOUTS[kind]}
    objects = {o.otype for o in cat.OBJECTS[kind]}
    if obj not in objects:
        return False
    if task in cat.TRANSFORMS:
        _, trait, appliance = cat.TRANSFORMS[task]
        if trait not in cat.TRAITS.get(obj, ()) or appliance not in layout:
            return False
    if task == "look_at_obj_in_light":
        return any(h in layout for h in cat.LAMP_HOSTS) and _homes(kind, obj, "") != []
    return recep in layout and cat.can_hold(recep, obj) and _homes(kind, obj, recep) != []


def _homes(kind: str, obj: str, recep: str) -> list[str]:
    """Receptacle types of this kind where ``obj`` may start (never the goal's own type)."""
    return [s.rtype for s in cat.LAYOUTS[kind] if s.rtype != recep and cat.can_hold(s.rtype, obj)]


def _candidates(task: str, kind: str) -> list[tuple[str, str]]:
    return [(obj, recep) for obj, recep in cat.TASK_PAIRS[task]
            if _feasible(task, kind, obj, recep)]


# Per task type, per room kind: the (object, receptacle) pairs a scene can stage.
CANDIDATES: dict[str, dict[str, list[tuple[str, str]]]] = {
    task: {kind: _candidates(task, kind) for kind in kinds}
    for task, kinds in cat.TASK_KINDS.items()
}


def draw_spec(rng: random.Random, seed: int, task_type: str, n_templates: int) -> Spec:
    """The first draws of a seed's stream: the task; the scene continues the same stream.

    The room kind is drawn as often as real games of the type use it, then a pair uniformly.
    """
    kinds = [k for k, pairs in CANDIDATES[task_type].items() if pairs]
    kind = rng.choices(kinds, [cat.TASK_KINDS[task_type][k] for k in kinds])[0]
    obj, recep = rng.choice(CANDIDATES[task_type][kind])
    toggle = "DeskLamp" if task_type == "look_at_obj_in_light" else ""
    return Spec(seed, task_type, kind, obj, recep, toggle, rng.randrange(n_templates))


# --- receptacles -----------------------------------------------------------------------------


def _required(spec: Spec, rng: random.Random) -> list[str]:
    """Receptacle types the task cannot do without: goal, appliance, lamp host, a start place."""
    layout = [s.rtype for s in cat.LAYOUTS[spec.kind]]
    need = [spec.recep] if spec.recep else []
    if spec.task_type in cat.TRANSFORMS:
        need.append(cat.TRANSFORMS[spec.task_type][2])
    if spec.toggle:
        hosts = [h for h in cat.LAMP_HOSTS if h in layout]
        need.append(rng.choices(hosts, [cat.LAMP_HOSTS[h] for h in hosts])[0])
    homes = _homes(spec.kind, spec.obj, spec.recep)
    need.append(rng.choices(homes, [_place_weight(spec.kind, spec.obj, h) for h in homes])[0])
    return need


def _place_weight(kind: str, otype: str, rtype: str) -> int:
    """How often real rooms of this kind put ``otype`` in ``rtype`` (1 when never seen)."""
    for o in cat.OBJECTS[kind]:
        if o.otype == otype:
            return dict(o.places).get(rtype, 1)
    return 1


def _counts(spec: Spec, rng: random.Random) -> dict[str, int]:
    required = _required(spec, rng)
    counts: dict[str, int] = {}
    for slot in cat.LAYOUTS[spec.kind]:
        present = rng.random() < slot.chance
        if present or slot.rtype in required:
            counts[slot.rtype] = rng.randint(slot.low, slot.high)
    _trim(counts, cat.LAYOUTS[spec.kind], required, rng)
    return counts


def _trim(counts: dict[str, int], layout: tuple[ReceptacleSlot, ...], required: list[str],
          rng: random.Random) -> None:
    """Cut the room to 6-12 receptacles, keeping every required type and every sure one."""
    cap = rng.randint(MIN_RECEPTACLES + 1, MAX_RECEPTACLES)
    sure = {s.rtype for s in layout if s.chance >= 1.0} | set(required)
    while sum(counts.values()) > cap:
        cuts = [t for t in counts if counts[t] > 1 or t not in sure]
        if not cuts:
            break
        t = rng.choice(cuts)
        counts[t] -= 1
        if counts[t] == 0:
            del counts[t]
    spare = [s for s in layout if counts.get(s.rtype, 0) < s.high]
    while sum(counts.values()) < MIN_RECEPTACLES and spare:
        slot = rng.choice(spare)
        counts[slot.rtype] = counts.get(slot.rtype, 0) + 1
        spare = [s for s in layout if counts.get(s.rtype, 0) < s.high]


def _receptacles(scene: Scene, counts: dict[str, int], rng: random.Random) -> None:
    for rtype, n in counts.items():
        for _ in range(n):
            rid = _unique(scene, partial(_receptacle_id, rtype, rng))
            location = _unique(scene, lambda: _location(rng))
            openable = rng.random() < cat.OPENABLE.get(rtype, 0.0)
            scene.receptacles.append(Receptacle(rid, rtype, location, openable))


def _unique(scene: Scene, make: Callable[[], str]) -> str:
    """Draw ids until one is new; ALFRED's ids are positions, so clashes are merely unlikely."""
    while True:
        value = make()
        if value not in scene.ids:
            scene.ids.add(value)
            return value


def _coord(value: float) -> str:
    """ALFRED's mangled coordinate: -0.14 -> ``_minus_00_dot_14``."""
    return f"{value:+06.2f}".replace("+", "_plus_").replace("-", "_minus_").replace(".", "_dot_")


def _position(rng: random.Random, height: float) -> tuple[float, float, float]:
    return (rng.uniform(-4.0, 4.0), height + rng.uniform(0.0, 0.1), rng.uniform(-4.0, 4.0))


def _mangle(name: str, xyz: tuple[float, float, float]) -> str:
    return name + "".join("_bar_" + _coord(v) for v in xyz)


def _receptacle_id(rtype: str, rng: random.Random) -> str:
    xyz = _position(rng, cat.HEIGHTS.get(rtype, 0.5))
    if rtype == "SinkBasin":
        return _mangle("Sink", xyz) + "_bar_SinkBasin"
    if rtype == "BathtubBasin":
        return _mangle("Bathtub", xyz) + "_bar_BathtubBasin"
    return _mangle(rtype, xyz)


def _location(rng: random.Random) -> str:
    """A navigation point ``loc|x|z|rotation|horizon`` in ALFRED's mangled form."""
    parts = (rng.randint(-12, 12), rng.randint(-12, 12), rng.randint(0, 3), rng.choice(_HORIZONS))
    return "loc" + "".join("_bar_" + str(p).replace("-", "_minus_") for p in parts)


# --- objects ---------------------------------------------------------------------------------


def _place(scene: Scene, otype: str, rng: random.Random, *, avoid: str = "",
           closed: bool = False) -> Thing | None:
    """Put one ``otype`` into a receptacle that can hold it, as often as real rooms do."""
    options = [r for r in scene.receptacles if r.rtype != avoid and cat.can_hold(r.rtype, otype)]
    if closed and any(r.openable for r in options):
        options = [r for r in options if r.openable]
    if not options:
        return None
    weights = [_place_weight(scene.spec.kind, otype, r.rtype) for r in options]
    host = rng.choices(options, weights)[0]
    thing = Thing(_object_id(scene, otype, host, rng), otype, host.location, host.id)
    scene.things.append(thing)
    return thing


def _object_id(scene: Scene, otype: str, host: Receptacle, rng: random.Random) -> str:
    base = _host_xyz(host.id)

    def make() -> str:
        xyz = (base[0] + rng.uniform(-0.4, 0.4), base[1] + rng.uniform(0.0, 0.3),
               base[2] + rng.uniform(-0.4, 0.4))
        return _mangle(otype, xyz)

    return _unique(scene, make)


def _host_xyz(rid: str) -> tuple[float, float, float]:
    nums = rid.split("_bar_")[1:4]
    values = [float(n.replace("_plus_", "+").replace("_minus_", "-").replace("_dot_", "."))
              for n in nums]
    return values[0], values[1], values[2]


def _targets(scene: Scene, rng: random.Random) -> None:
    """Instances of the task's object; the expert takes the ones a planner would, in the open.

    A pick task's instances never start in the goal's receptacle type (the goal would hold
    already); a clean/heat/cool task may have a spare one there, still dirty, cold or warm.
    """
    spec = scene.spec
    pick_two = spec.task_type == "pick_two_obj_and_place"
    n = rng.randint(2, 4) if pick_two else rng.choice((1, 1, 2, 3))
    picking = spec.task_type in ("pick_and_place_simple", "pick_two_obj_and_place")
    closed_first = rng.random() < CLOSED_TARGET_CHANCE
    for i in range(n):
        avoid = spec.recep if picking or i < 2 else ""
        thing = _place(scene, spec.obj, rng, avoid=avoid, closed=closed_first and i == 0)
        if thing is not None:
            scene.targets.append(thing.id)
    scene.targets.sort(key=lambda oid: _expert_rank(scene, oid))


def _expert_rank(scene: Scene, oid: str) -> tuple[bool, bool]:
    host = next(r for r in scene.receptacles if r.id == _host_of(scene, oid))
    return host.rtype == scene.spec.recep, host.openable


def _host_of(scene: Scene, oid: str) -> str | None:
    return next(t.receptacle for t in scene.things if t.id == oid)


def _lamps(scene: Scene, rng: random.Random) -> None:
    """Desk lamps on tables and desks (always one for a look task); floor lamps on the floor."""
    hosts = [r for r in scene.receptacles if r.rtype in cat.LAMP_HOSTS]
    if scene.spec.toggle:
        host = rng.choices(hosts, [cat.LAMP_HOSTS[h.rtype] for h in hosts])[0]
        scene.lamp = _lamp(scene, "DeskLamp", host, rng).id
    elif hosts and scene.spec.kind in ("bedroom", "living") and rng.random() < 0.4:
        _lamp(scene, "DeskLamp", rng.choice(hosts), rng)
    if scene.spec.kind in ("bedroom", "living") and rng.random() < 0.3:
        _lamp(scene, "FloorLamp", rng.choice(scene.receptacles), rng, on_floor=True)


def _lamp(scene: Scene, otype: str, host: Receptacle, rng: random.Random, *,
          on_floor: bool = False) -> Thing:
    thing = Thing(_object_id(scene, otype, host, rng), otype, host.location,
                  None if on_floor else host.id)
    scene.things.append(thing)
    return thing


def _distractors(scene: Scene, rng: random.Random) -> None:
    """Other things a real room of this kind holds, one to two per receptacle in all.

    Types are drawn in a weighted random order (weight: how many real rooms hold the type), so
    common things (knives in kitchens, pillows in bedrooms) come first and rare ones now and then.
    """
    budget = rng.randint(len(scene.receptacles), 2 * len(scene.receptacles))
    pool = [o for o in cat.OBJECTS[scene.spec.kind] if o.otype != scene.spec.obj]
    keys = [rng.random() ** (1.0 / o.chance) for o in pool]
    for i in sorted(range(len(pool)), key=keys.__getitem__, reverse=True):
        copies = min(budget, rng.choice((1, 1, 1, 2, 2, 3)))
        budget -= sum(_place(scene, pool[i].otype, rng) is not None for _ in range(copies))
        if budget <= 0:
            break


def _goal_receptacle(scene: Scene, rng: random.Random) -> None:
    if scene.spec.recep:
        options = [r.id for r in scene.receptacles if r.rtype == scene.spec.recep]
        scene.goal_receptacle = rng.choice(options)


def build_scene(spec: Spec, rng: random.Random) -> Scene:
    """A room for ``spec``; continues the stream ``draw_spec`` started."""
    scene = Scene(spec, "", [], [], [], None, None)
    _receptacles(scene, _counts(spec, rng), rng)
    scene.agent_location = _unique(scene, lambda: _location(rng))
    _targets(scene, rng)
    _lamps(scene, rng)
    _distractors(scene, rng)
    _goal_receptacle(scene, rng)
    scene.cool_in_fridge = rng.random() < 0.25  # some fridges keep their food cold already
    return scene
