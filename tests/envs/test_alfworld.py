"""The ALFWorld adapter on real games: task lists, expert plans, progress, limits, errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from mctsep.envs.alfworld import (
    PAPER_TASK_TYPES,
    AlfworldEnv,
    AlfworldTasks,
    parse_goal,
)
from mctsep.envs.base import EnvError, Task
from mctsep.envs.expert_replay import replay_expert

pytestmark = pytest.mark.alfworld


def first_of_each_type(tasks: list[Task]) -> list[Task]:
    seen: dict[str, Task] = {}
    for task in tasks:
        seen.setdefault(task.task_type, task)
    return [seen[name] for name in PAPER_TASK_TYPES]


def test_split_counts_match_the_benchmark(alfworld_tasks: AlfworldTasks) -> None:
    assert len(alfworld_tasks.tasks("valid_seen")) == 140
    assert len(alfworld_tasks.tasks("valid_train")) == 200
    counts = Counter(t.task_type for t in alfworld_tasks.tasks("valid_seen"))
    assert set(counts) == set(PAPER_TASK_TYPES)
    assert counts["Pick&Place"] == 35 and counts["Look-in-Light"] == 13


def test_task_ids_are_relative_and_sorted(alfworld_tasks: AlfworldTasks) -> None:
    tasks = alfworld_tasks.tasks("valid_seen")
    ids = [t.id for t in tasks]
    assert ids == sorted(ids)
    assert all(i.startswith("json_2.1.1/valid_seen/") and i.endswith("game.tw-pddl") for i in ids)


@pytest.mark.parametrize("split", ["valid_seen", "valid_train"])
def test_expert_plan_solves_one_game_of_each_type(
    alfworld_tasks: AlfworldTasks, alfworld_env: AlfworldEnv, split: str
) -> None:
    for task in first_of_each_type(alfworld_tasks.tasks(split)):
        result = replay_expert(alfworld_env, task)
        assert result.won, f"{task.id}: {result.reason}"
        assert result.reason == "", result.reason  # won at the last step, not before
        assert result.progress[-1] == 1.0
        if task.task_type != "Look-in-Light":  # its win comes with the first pickup
            assert 0.5 in result.progress, f"{task.id}: no partial progress on the way"
        assert result.progress[0] in (0.0, 0.5)


def test_first_observation_is_alfworlds_own(
    alfworld_tasks: AlfworldTasks, alfworld_env: AlfworldEnv
) -> None:
    task = alfworld_tasks.tasks("valid_seen")[0]
    obs = alfworld_env.reset(task)
    assert obs.startswith("-= Welcome to TextWorld, ALFRED! =-")
    assert obs.rstrip().endswith(f"Your task is to: {task.goal}.")
    assert "look" in alfworld_env.actions()


def test_useless_command_changes_nothing(
    alfworld_tasks: AlfworldTasks, alfworld_env: AlfworldEnv
) -> None:
    alfworld_env.reset(alfworld_tasks.tasks("valid_seen")[1])
    before = alfworld_env.actions()
    step = alfworld_env.step("fly to the moon")
    assert step.observation == "Nothing happens."
    assert not step.won and not step.done and step.progress == 0.0
    assert alfworld_env.actions() == before


def test_max_steps_ends_the_episode(alfworld_tasks: AlfworldTasks) -> None:
    env = AlfworldEnv(max_steps=3)
    env.reset(alfworld_tasks.tasks("valid_seen")[2])
    dones = [env.step("look").done for _ in range(3)]
    assert dones == [False, False, True]
    with pytest.raises(RuntimeError, match="episode ended"):
        env.step("look")


def test_same_actions_give_same_observations(alfworld_tasks: AlfworldTasks) -> None:
    task = alfworld_tasks.tasks("valid_seen")[5]
    runs = []
    for _ in range(2):
        env = AlfworldEnv()
        obs = [env.reset(task)]
        plan = env.expert() or []
        for action in plan[:4]:
            obs.append(env.step(action).observation)
        obs.append(repr(env.actions()))
        runs.append(obs)
    assert runs[0] == runs[1]


def test_goal_parsing_covers_every_type(alfworld_tasks: AlfworldTasks) -> None:
    kinds = {}
    for task in first_of_each_type(alfworld_tasks.tasks("valid_seen")):
        problem = json.loads(Path(task.source).read_text())["pddl_problem"]
        kinds[task.task_type] = parse_goal(problem)
    assert kinds["Heat&Place"].transform == "ishot"
    assert kinds["Pick-2&Place"].kind == "pick_two_obj_and_place"
    assert kinds["Look-in-Light"].receptacle_type is None
    assert kinds["Look-in-Light"].object_type not in ("desklamptype", "floorlamptype")


# --- bad input -----------------------------------------------------------------------------


def test_missing_data_path_names_the_fix(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ALFWORLD_DATA", raising=False)
    with pytest.raises(EnvError, match="ALFWORLD_DATA is not set"):
        AlfworldTasks()


def test_wrong_split_lists_the_available_ones(alfworld_tasks: AlfworldTasks) -> None:
    with pytest.raises(EnvError, match="available: train, valid_train, valid_seen"):
        alfworld_tasks.tasks("valid_sen")


def test_corrupt_game_file_names_the_file(tmp_path) -> None:
    game_dir = tmp_path / "json_2.1.1" / "valid_seen" / "pick_and_place_simple-X-None-Y-1" / "t"
    game_dir.mkdir(parents=True)
    (game_dir / "game.tw-pddl").write_text('{"pddl_domain": "(define')
    with pytest.raises(EnvError, match=r"corrupt game file .*game\.tw-pddl"):
        AlfworldTasks(tmp_path).tasks("valid_seen")


def _cli(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    full_env = {**os.environ, **env}
    return subprocess.run(
        [sys.executable, "-m", "mctsep", *args],
        capture_output=True, text=True, env=full_env, timeout=120,
    )


@pytest.mark.parametrize(
    ("args", "env", "expected"),
    [
        (("envs", "list"), {"ALFWORLD_DATA": ""}, "ALFWORLD_DATA is not set"),
        (("envs", "list"), {"ALFWORLD_DATA": "/nonexistent/alf"}, "/nonexistent/alf has no"),
        (("envs", "expert", "--split", "nope"), {}, "no ALFWorld split 'nope'"),
    ],
)
def test_cli_bad_input_is_one_line_without_traceback(
    alfworld_data, args: tuple[str, ...], env: dict[str, str], expected: str
) -> None:
    proc = _cli(*args, **{"ALFWORLD_DATA": str(alfworld_data), **env})
    assert proc.returncode == 2
    assert expected in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert len(proc.stderr.strip().splitlines()) == 1


def test_cli_corrupt_game_file(tmp_path) -> None:
    game_dir = tmp_path / "json_2.1.1" / "valid_seen" / "pick_and_place_simple-X-None-Y-1" / "t"
    game_dir.mkdir(parents=True)
    (game_dir / "game.tw-pddl").write_text("not json")
    proc = _cli("envs", "expert", "--split", "valid_seen", ALFWORLD_DATA=str(tmp_path))
    assert proc.returncode == 2
    assert "corrupt game file" in proc.stderr and "game.tw-pddl" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_first_state_read_from_pddl_is_the_engines(
    alfworld_tasks: AlfworldTasks, alfworld_env: AlfworldEnv
) -> None:
    """start_progress reads :init without the engine; after a command that changes nothing,
    the engine's own progress of each game of every type must be the same, 0."""
    from mctsep.envs.alfworld import start_progress
    from mctsep.envs.alfworld.engine import load_game
    from mctsep.envs.alfworld.progress import initial_facts

    for task in first_of_each_type(alfworld_tasks.tasks("valid_seen")):
        problem = load_game(task)["pddl_problem"]
        names = {f.name for f in initial_facts(problem)}
        assert {"objecttype", "receptacletype", "inreceptacle"} <= names
        alfworld_env.reset(task)
        assert start_progress(problem) == 0.0
        assert alfworld_env.step("look").progress == start_progress(problem)


def test_a_pick_two_game_with_an_object_already_placed_fails_the_check(
    alfworld_tasks: AlfworldTasks,
) -> None:
    import re

    from mctsep.envs.alfworld import start_progress
    from mctsep.envs.alfworld.engine import load_game

    task = next(t for t in alfworld_tasks.tasks("valid_seen") if t.task_type == "Pick-2&Place")
    problem = load_game(task)["pddl_problem"]
    goal = parse_goal(problem)
    init = problem[: problem.find("(:goal")].lower()
    target = re.search(rf"\(objecttype ([\w.\-]+) {goal.object_type}\)", init).group(1)
    place = re.search(rf"\(receptacletype ([\w.\-]+) {goal.receptacle_type}\)", init).group(1)
    placed = problem.replace("(:init", f"(:init (inReceptacle {target} {place})", 1)
    assert start_progress(problem) == 0.0 and start_progress(placed) == 0.5


def test_cli_envs_check_finds_no_task_that_starts_rewarded(alfworld_data: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "mctsep", "envs", "check", "--split", "valid_seen"],
        capture_output=True, text=True, env={**os.environ, "ALFWORLD_DATA": str(alfworld_data)},
    )
    assert result.returncode == 0, result.stderr[-2000:]
    row = next(line for line in result.stdout.splitlines() if line.startswith("| valid_seen"))
    assert [c.strip() for c in row.strip("|").split("|")] == ["valid_seen", "140", "0"]
