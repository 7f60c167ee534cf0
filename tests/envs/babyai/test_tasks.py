"""BabyAI tasks: disjoint seed ranges, a fixed interleaved order, ids that round-trip, goals
that are minigrid's missions."""

from __future__ import annotations

import pytest

from mctsep.core.errors import EnvError
from mctsep.envs.babyai.levels import LEVELS, TASK_TYPES, make_level, reset_level
from mctsep.envs.babyai.tasks import (
    SPLITS,
    BabyAITasks,
    parse_task_id,
    slug,
    split_of,
    task_id,
)
from tests.envs.babyai.helpers import eval_tasks


def test_the_levels_go_from_easy_to_hard() -> None:
    assert TASK_TYPES == ("GoToRedBallGrey", "GoToLocal", "PickupLoc", "PutNextLocal", "Open")
    assert [level.gym_id for level in LEVELS][-1] == "BabyAI-Open-v0"


def test_splits_are_disjoint_and_sized() -> None:
    source = BabyAITasks()
    assert source.splits() == ["train", "valid", "test"]
    assert source.split_sizes() == {"train": 1000, "valid": 100, "test": 250}
    seeds = {name: set(r) for name, r in SPLITS.items()}
    assert not seeds["train"] & seeds["valid"] and not seeds["train"] & seeds["test"]
    assert not seeds["valid"] & seeds["test"]
    ids = {name: {t.id for t in source.tasks(name)} for name in ("valid", "test")}
    assert len(ids["test"]) == 250 and len(ids["valid"]) == 100
    assert not ids["valid"] & ids["test"]
    assert all(split_of(parse_task_id(i)[1]) == "test" for i in ids["test"])
    assert split_of(500) is None


def test_order_is_fixed_and_interleaves_the_levels() -> None:
    tasks = BabyAITasks().tasks("test")
    assert tuple(tasks) == eval_tasks()  # a second listing (cached or not) is the same list
    assert [t.task_type for t in tasks[:5]] == list(TASK_TYPES)  # --limit 5 covers each level
    assert tasks[0].id == "babyai:BabyAI-GoToRedBallGrey-v0/2000000000"
    assert tasks[5].id == "babyai:BabyAI-GoToRedBallGrey-v0/2000000001"
    assert {t.env for t in tasks} == {"babyai"}
    assert {t.env for t in BabyAITasks().tasks("valid")} == {"babyai"}  # in either mode


def test_goal_is_the_mission_minigrid_generates() -> None:
    tasks = eval_tasks()
    assert [t.goal for t in tasks[:5]] == [
        "go to the red ball", "go to the purple key", "pick up a ball on your right",
        "put the purple box next to the grey key", "open a purple door"]
    for task in tasks[5:15]:
        level, seed = parse_task_id(task.id)
        env = make_level(level.gym_id)
        reset_level(env, seed)
        assert env.mission == task.goal and task.task_type == level.name
        assert task.source == level.gym_id


def test_ids_round_trip_and_name_files() -> None:
    level = LEVELS[3]
    tid = task_id(level, 2_000_000_007)
    assert tid == "babyai:BabyAI-PutNextLocal-v0/2000000007"
    assert parse_task_id(tid) == (level, 2_000_000_007)
    task = BabyAITasks().task(level, 2_000_000_007)
    assert slug(task) == "PutNextLocal-2000000007"


@pytest.mark.parametrize("bad", ["babyai:BabyAI-BossLevel-v0/3", "babyai:GoToLocal/3",
                                 "webshop:synthetic/3", "babyai:BabyAI-GoToLocal-v0/x"])
def test_a_foreign_id_is_a_clear_error(bad: str) -> None:
    with pytest.raises(EnvError, match="not a BabyAI task id"):
        parse_task_id(bad)


def test_an_unknown_split_is_a_clear_error() -> None:
    with pytest.raises(EnvError, match="no BabyAI split 'dev'"):
        BabyAITasks().tasks("dev")
