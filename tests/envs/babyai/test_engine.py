"""BabyAIEnv: the protocol, invalid actions, the step cap, the outcome reward, the visual mode,
exact snapshots and determinism given (task, action prefix)."""

from __future__ import annotations

import copy
import dataclasses
import random

import numpy as np
import pytest

from mctsep.core.errors import EnvError
from mctsep.core.types import Observation, Snapshot
from mctsep.envs.babyai.actions import ACTION_INDEX
from mctsep.envs.babyai.engine import VIEW_LINE, BabyAIEnv
from mctsep.envs.babyai.levels import TASK_TYPES
from mctsep.envs.base import Env
from tests.envs.babyai.helpers import eval_tasks, of_level, world


def walk(env: BabyAIEnv, n: int, seed: int | str) -> list[str]:
    """Play ``n`` seeded random admissible actions that do not end the episode (tried first on
    a copy of minigrid's env, not through the engine under test); return them."""
    rng = random.Random(seed)
    played = []
    for _ in range(n):
        options = env.actions()
        rng.shuffle(options)
        for action in options:
            _obs, _r, ended, _t, _i = copy.deepcopy(env.minigrid).step(ACTION_INDEX[action])
            if not ended:
                env.step(action)
                played.append(action)
                break
    return played


def test_protocol_reset_step_and_actions() -> None:
    env = BabyAIEnv()
    assert isinstance(env, Env)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step("turn left")
    task = eval_tasks()[1]
    first = env.reset(task)
    assert first.startswith(f"Your task is to: {task.goal}\n\n")
    assert env.actions()[:2] == ["turn left", "turn right"]
    step = env.step("turn left")
    assert (step.reward, step.done, step.won, step.progress) == (0.0, False, False, 0.0)
    assert step.image is None and step.observation == "\n".join(env.description())
    assert env.steps == 1 and env.minigrid.step_count == 1


@pytest.mark.parametrize("action", ["foo", "", "Turn Left", "done", "pick up"])
def test_an_invalid_action_changes_nothing_but_counts_a_step(action: str) -> None:
    env = BabyAIEnv(max_steps=3)
    env.reset(eval_tasks()[0])  # nothing in front: "pick up" does nothing here either
    assert action not in env.actions()
    before = world(env)
    step = env.step(action)
    after = world(env)
    assert after[:4] == before[:4] and after[-1] == before[-1]  # grid, agent, carried, text
    assert (env.steps, env.minigrid.step_count) == (1, 1)
    assert (step.reward, step.done, step.won) == (0.0, False, False)
    env.step(action)
    assert env.step(action).done and env.actions() == []  # the cap counts invalid steps too
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step("turn left")


def test_the_step_cap_ends_a_lost_episode() -> None:
    env = BabyAIEnv(max_steps=4)
    env.reset(eval_tasks()[4])
    steps = [env.step("turn left") for _ in range(4)]
    assert [s.done for s in steps] == [False, False, False, True]
    assert not steps[-1].won and steps[-1].progress == 0.0


@pytest.mark.parametrize("level", TASK_TYPES)
def test_winning_pays_one_at_the_last_step(level: str) -> None:
    env = BabyAIEnv(max_steps=500)
    env.reset(of_level(level)[0])
    plan = env.expert()
    assert plan
    steps = [env.step(a) for a in plan]
    assert all(not s.done and s.progress == 0.0 for s in steps[:-1])
    assert steps[-1].done and steps[-1].won
    assert steps[-1].reward == steps[-1].progress == 1.0
    assert env.actions() == []


def test_visual_mode_gives_the_agents_view_as_a_frame() -> None:
    env = BabyAIEnv(mode="visual")
    task = eval_tasks()[3]
    first = env.reset(task)
    assert first == f"Your task is to: {task.goal}\n\n{VIEW_LINE}"
    frame = env.observation().image
    assert isinstance(frame, np.ndarray) and frame.shape == (224, 224, 3)
    assert frame.dtype == np.uint8
    assert np.array_equal(frame, env.minigrid.get_pov_render(32))  # the view, not the map
    plan = env.expert()
    assert plan is not None and "pick up" in plan
    steps = [env.step(a) for a in plan[: plan.index("pick up") + 1]]
    assert all(s.image is not None and s.image.shape == (224, 224, 3) for s in steps)
    assert not np.array_equal(steps[0].image, frame)
    carried = env.observation()
    assert isinstance(carried, Observation)
    assert carried.text.startswith(VIEW_LINE + "\nYou carry a ")
    small = BabyAIEnv(mode="visual", tile_size=16)
    small.reset(task)
    assert small.frame().shape == (112, 112, 3)  # BALROG's size


def test_text_mode_can_still_draw_the_frame_but_does_not_send_it() -> None:
    env = BabyAIEnv()
    env.reset(eval_tasks()[0])
    assert env.observation().image is None and env.frame().shape == (224, 224, 3)


def test_bad_settings_are_clear_errors() -> None:
    with pytest.raises(EnvError, match="unknown BabyAI observation mode 'rgb'"):
        BabyAIEnv(mode="rgb")
    with pytest.raises(EnvError, match="max_steps"):
        BabyAIEnv(max_steps=0)
    env = BabyAIEnv()
    task = dataclasses.replace(eval_tasks()[0], goal="go to the blue ball")
    with pytest.raises(EnvError, match="written for another minigrid"):
        env.reset(task)


@pytest.mark.parametrize("level", TASK_TYPES)
def test_restore_is_exact_and_reusable(level: str) -> None:
    env = BabyAIEnv(max_steps=500)
    task = of_level(level)[0]
    env.reset(task)
    walk(env, 12, seed=1)
    snap = env.snapshot()
    here, actions = world(env), env.actions()
    tail = walk(env, 20, seed=2)
    end = world(env)
    assert len(tail) == 20 and end != here
    for _ in range(2):  # a snapshot survives being restored and played on
        env.restore(snap)
        assert world(env) == here and env.actions() == actions
        for action in tail:
            env.step(action)
        assert world(env) == end


def test_restore_keeps_what_the_verifier_remembers() -> None:
    """PutNext succeeds on a drop only if the object was carried a step before (the verifier's
    own memory): a snapshot taken while carrying must keep that."""
    env = BabyAIEnv(max_steps=500)
    env.reset(of_level("PutNextLocal")[0])
    plan = env.expert()
    assert plan is not None and plan[-1] == "drop"
    for action in plan[:-1]:
        env.step(action)
    snap = env.snapshot()
    other = BabyAIEnv(max_steps=500)
    other.reset(eval_tasks()[0])  # another task, another level
    other.restore(snap)
    assert other.task == snap.task and other.minigrid.carrying is not None
    assert other.step("drop").won


def test_replay_fallback_equals_the_fast_path() -> None:
    env = BabyAIEnv(max_steps=500)
    env.reset(of_level("Open")[0])
    walk(env, 25, seed=3)
    snap = env.snapshot()
    fast = BabyAIEnv(max_steps=500)
    fast.restore(snap)
    slow = BabyAIEnv(max_steps=500)
    slow.restore(Snapshot(snap.task, snap.actions))  # no payload: reset + replay
    assert world(fast) == world(slow) == world(env)
    assert np.array_equal(fast.frame(), slow.frame())


@pytest.mark.parametrize("mode", ["text", "visual"])
def test_deterministic_given_task_and_action_prefix(mode: str) -> None:
    for task in eval_tasks()[:5]:
        a, b = BabyAIEnv(max_steps=500, mode=mode), BabyAIEnv(max_steps=500, mode=mode)
        assert a.reset(task) == b.reset(task)
        played = walk(a, 30, seed=task.id)
        observed_b = [b.step(action) for action in played]
        assert world(a) == world(b)
        assert observed_b[-1].observation == a.observation().text
        if mode == "visual":
            assert np.array_equal(observed_b[-1].image, a.frame())
        a.replay(task, played)  # the same engine, reset and played again
        assert world(a) == world(b)
