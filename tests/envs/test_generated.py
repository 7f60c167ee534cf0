"""Generated ALFWorld games: real-engine wins, the exact tw-pddl format, determinism, splits.

Needs no data set (that is the point of generated games), only the installed alfworld package.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import runpy
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from mctsep.envs.alfworld import generated as gen
from mctsep.envs.alfworld.generated import catalog, render
from mctsep.envs.alfworld.generated.verify import check_games
from mctsep.envs.base import EnvError

SEEDS_PER_TYPE = 20
ALL_TYPES_SEEDS = range(len(gen.TASK_TYPES) * SEEDS_PER_TYPE)  # seed % 6 -> 20 of each type


def _alfworld_file(*parts: str) -> Path:
    return render._alfworld_dir().joinpath(*parts)


def _init_facts(problem: str) -> list[tuple[str, ...]]:
    init = problem.split("(:init", 1)[1].split("(:goal", 1)[0]
    return [tuple(f.split()) for f in re.findall(r"\(([^()]+)\)", init)]


# --- the real engine -------------------------------------------------------------------------


@pytest.mark.slow
def test_every_type_is_won_by_its_walkthrough_on_the_engine() -> None:
    """6 types x 20 seeds: loads, shows the goal, every step admissible, won at the last only."""
    assert Counter(gen.task_type_for_seed(s) for s in ALL_TYPES_SEEDS) == {
        t: SEEDS_PER_TYPE for t in gen.TASK_TYPES
    }
    test_seeds = list(gen.SPLITS["test"][:6])
    checks = check_games([*ALL_TYPES_SEEDS, *test_seeds], workers=min(2, os.cpu_count() or 1))
    failures = [f"seed {c.seed}: {c.reason}" for c in checks if not c.ok]
    assert not failures, "\n".join(failures)
    assert [c.seed for c in checks] == [*ALL_TYPES_SEEDS, *test_seeds]


# --- the tw-pddl format ----------------------------------------------------------------------


def test_game_has_exactly_the_real_format() -> None:
    game = gen.game_data(0)
    assert list(game) == ["pddl_domain", "grammar", "pddl_problem", "solvable", "walkthrough"]
    assert game["solvable"] is True
    plan = game["walkthrough"]
    assert isinstance(plan, list) and plan and all(isinstance(c, str) for c in plan)
    json.dumps(game)  # plain JSON, as a game.tw-pddl file is


def test_domain_and_grammar_are_alfworlds_own() -> None:
    shipped_grammar = _alfworld_file("data", "alfred.twl2").read_text()
    for seed in range(6):
        game, goal = gen.game_data(seed), gen.goal_for_seed(seed)
        assert game["pddl_domain"] == _alfworld_file("data", "alfred.pddl").read_text()
        assert game["grammar"] == shipped_grammar.replace("UNKNOWN GOAL", goal)
        assert f'"rhs": "Your task is to: {goal}."' in game["grammar"]


def test_goals_and_descriptions_come_from_the_goal_library() -> None:
    library = runpy.run_path(str(_alfworld_file("gen", "goal_library.py")))["gdict"]
    for seed in range(12):
        spec = gen.spec_for_seed(seed)
        entry = library[spec.task_type]
        pddl = entry["pddl"].replace("#", "-").format(
            obj=spec.obj, recep=spec.recep, toggle=spec.toggle
        )
        assert gen.game_data(seed)["pddl_problem"].endswith(pddl)
        texts = [
            t.format(obj=spec.obj.lower(), recep=spec.recep.lower(), toggle=spec.toggle.lower())
            for t in entry["templates"]
        ]
        assert gen.goal_for_seed(seed) in texts


def test_can_contain_is_alfworlds_table() -> None:
    constants = runpy.run_path(str(_alfworld_file("gen", "constants.py")))
    table = constants["VAL_RECEPTACLE_OBJECTS"]
    used = {o.otype for objs in catalog.OBJECTS.values() for o in objs}
    for rtype, holds in catalog.HOLDS.items():
        assert holds <= set(table[rtype]), rtype
        missing = set(table[rtype]) & used - holds
        assert not missing, f"{rtype} misses {missing}"


def test_catalog_places_objects_where_they_fit() -> None:
    for kind, objects in catalog.OBJECTS.items():
        layout = {s.rtype for s in catalog.LAYOUTS[kind]}
        for obj in objects:
            for rtype, _ in obj.places:
                assert rtype in layout, f"{kind}: {obj.otype} placed in absent {rtype}"
                assert catalog.can_hold(rtype, obj.otype), f"{kind}: {rtype} can't hold {obj.otype}"


def test_display_names_mirror_the_demangler() -> None:
    from alfworld.agents.utils.misc import Demangler

    class Info:
        def __init__(self, id_: str) -> None:
            self.id = id_

    problem = gen.game_data(2)["pddl_problem"]
    ids = re.findall(r"^\s*(\S+_bar_\S+) - (?:object|receptacle)$", problem, re.M)
    infos = {i.lower(): Info(i.lower()) for i in ids}
    theirs = Demangler(game_infos=infos)
    ours = render.display_names(ids)
    for i in ids:
        assert ours[i] == theirs.demangle_alfred_name(i.lower()), i


# --- scenes ----------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(0, 600, 7))
def test_scenes_are_small_realistic_and_staged_for_the_task(seed: int) -> None:
    spec = gen.spec_for_seed(seed)
    facts = _init_facts(gen.game_data(seed)["pddl_problem"])
    rtypes = [f[2][: -len("Type")] for f in facts if f[0] == "receptacleType"]
    otypes = [f[2][: -len("Type")] for f in facts if f[0] == "objectType"]
    assert 6 <= len(rtypes) <= 12
    assert not any(f[0] == "opened" for f in facts)  # every door starts closed
    assert len(set(otypes) - {spec.obj, "DeskLamp", "FloorLamp"}) >= 2  # distractors
    if spec.recep:
        assert spec.recep in rtypes
    wanted = otypes.count(spec.obj)
    assert wanted >= (2 if spec.task_type == "pick_two_obj_and_place" else 1)
    needs = {
        "pick_clean_then_place_in_recep": "SinkBasin",
        "pick_heat_then_place_in_recep": "Microwave",
        "pick_cool_then_place_in_recep": "Fridge",
    }
    if spec.task_type in needs:
        assert needs[spec.task_type] in rtypes
    if spec.task_type == "look_at_obj_in_light":
        lamps = {f[1] for f in facts if f[0] == "objectType" and f[2] == "DeskLampType"}
        assert any(f[0] == "toggleable" and f[1] in lamps for f in facts)
        assert any(f[0] == "inReceptacle" and f[1] in lamps for f in facts)


def test_scene_mix_over_many_seeds() -> None:
    """Across seeds: all four room kinds, targets behind doors sometimes, plans of real length."""
    specs = [gen.spec_for_seed(s) for s in range(600)]
    assert {s.kind for s in specs} == {"kitchen", "living", "bedroom", "bath"}
    plans = [gen.game_data(s)["walkthrough"] for s in range(600)]
    opens = sum(any(c.startswith("open ") for c in p) for p in plans)
    assert 0.15 < opens / len(plans) < 0.7
    by_type: dict[str, list[int]] = {}
    for spec, plan in zip(specs, plans, strict=True):
        by_type.setdefault(spec.task_type, []).append(len(plan))
    # Real walkthroughs: 3-6 steps for pick, 3-4 look, 4-8 clean/heat/cool, 5-10 pick two.
    assert max(by_type["look_at_obj_in_light"]) <= 5
    assert min(by_type["pick_two_obj_and_place"]) >= 5
    assert max(max(v) for v in by_type.values()) <= 11


# --- determinism and splits ------------------------------------------------------------------


def _digest(seeds: range) -> str:
    blob = json.dumps([gen.game_data(s) for s in seeds], sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def test_same_seed_same_game_byte_for_byte() -> None:
    seeds = range(12)
    first = _digest(seeds)
    gen._game.cache_clear()
    assert _digest(seeds) == first
    assert gen.game_data(5) is not gen.game_data(5)  # callers get copies of the cached game
    code = (
        "import hashlib, json; from mctsep.envs.alfworld import generated as g; "
        "print(hashlib.sha256(json.dumps([g.game_data(s) for s in range(12)], "
        "sort_keys=True).encode()).hexdigest())"
    )
    for hash_seed in ("0", "12345"):  # set iteration order must not leak into games
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, check=True, timeout=120)
        assert out.stdout.strip() == first


def test_every_seed_gives_a_different_problem() -> None:
    seeds = [*range(600), *gen.SPLITS["test"][:300]]
    problems = {gen.game_data(s)["pddl_problem"].split("(:objects", 1)[1] for s in seeds}
    assert len(problems) == len(seeds)


def test_train_and_test_are_disjoint_and_typed() -> None:
    source = gen.GeneratedTasks()
    assert source.splits() == ["train", "test"]
    train, test = source.tasks("train"), source.tasks("test")
    assert len(train) == len(gen.SPLITS["train"]) and len(test) == len(gen.SPLITS["test"])
    assert not {t.source for t in train} & {t.source for t in test}
    assert len({t.id for t in train + test}) == len(train) + len(test)
    head = source.tasks("train", n=12)
    assert head == train[:12]
    assert [t.task_type for t in head[:6]] == [
        "Pick&Place", "Look-in-Light", "Clean&Place", "Heat&Place", "Cool&Place", "Pick-2&Place",
    ]
    task = test[0]
    seed = gen.SPLITS["test"][0]
    assert task.id == f"generated/test/{seed}" and task.source == f"generated:{seed}"
    assert task.env == "alfworld" and task.goal == gen.goal_for_seed(seed)
    assert gen.seed_of(task.source) == seed and gen.seed_of("json_2.1.1/x/game.tw-pddl") is None
    counts = Counter(t.task_type for t in source.tasks("test", n=120))
    assert set(counts.values()) == {20}


def test_bad_input_names_the_fix() -> None:
    source = gen.GeneratedTasks()
    with pytest.raises(EnvError, match="available: train, test"):
        source.tasks("valid_seen")
    with pytest.raises(EnvError, match="non-negative"):
        source.tasks("train", n=-1)
    with pytest.raises(EnvError, match="non-negative integer"):
        gen.game_data(-3)
    with pytest.raises(EnvError, match="generated:<seed>"):
        gen.seed_of("generated:abc")


# --- through the mctsep adapter --------------------------------------------------------------


def test_generated_games_play_through_the_adapter() -> None:
    alfworld = pytest.importorskip("mctsep.envs.alfworld")
    from mctsep.envs.expert_replay import replay_expert

    env = alfworld.AlfworldEnv()
    for task in gen.GeneratedTasks().tasks("test", n=6):
        first = env.reset(task)
        assert first.rstrip().endswith(f"Your task is to: {task.goal}.")
        assert env.expert() == gen.game_data(gen.seed_of(task.source))["walkthrough"]
        result = replay_expert(env, task)
        assert result.won and result.reason == "", f"{task.id}: {result.reason}"
        assert result.progress[-1] == 1.0
