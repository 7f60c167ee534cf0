"""The admissible actions are exactly those that change minigrid's state."""

from __future__ import annotations

import copy
import random

import pytest
from minigrid.core.world_object import Ball, Door, Key

from mctsep.envs.babyai.actions import ACTION_INDEX, ACTION_NAMES, effective
from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.envs.babyai.levels import TASK_TYPES
from tests.envs.babyai.helpers import of_level


def _state(m) -> tuple:
    carrying = None if m.carrying is None else m.carrying.encode()
    return (m.grid.encode().tobytes(), tuple(int(v) for v in m.agent_pos), int(m.agent_dir),
            carrying)


def test_the_six_actions_are_balrogs_in_minigrids_order() -> None:
    assert ACTION_NAMES == ("turn left", "turn right", "go forward", "pick up", "drop", "toggle")
    from minigrid.core.actions import Actions

    assert [ACTION_INDEX[n] for n in ACTION_NAMES] == [
        Actions.left, Actions.right, Actions.forward, Actions.pickup, Actions.drop,
        Actions.toggle]


@pytest.mark.parametrize("level", TASK_TYPES)
def test_listed_iff_stepping_it_changes_the_state(level: str) -> None:
    """On random walks: every listed action changes the grid, the agent or what it carries;
    every action not listed leaves all of them as they were."""
    env = BabyAIEnv(max_steps=1000)
    rng = random.Random(level)
    seen: set[str] = set()
    for task in of_level(level, 2):
        env.reset(task)
        for _ in range(30):
            m = env.minigrid
            listed = env.actions()
            assert listed == effective(m) and listed == [a for a in ACTION_NAMES if a in listed]
            before = _state(m)
            for action in ACTION_NAMES:
                trial = copy.deepcopy(m)
                trial.step(ACTION_INDEX[action])
                assert (_state(trial) != before) == (action in listed), (task.id, action)
            seen.update(listed)
            if env.step(rng.choice(listed)).done:
                break
    assert {"turn left", "turn right", "go forward"} <= seen


def test_pick_up_drop_and_locked_doors() -> None:
    env = BabyAIEnv()
    env.reset(of_level("GoToLocal")[0])
    m = env.minigrid
    x, y = (int(v) for v in m.front_pos)
    m.grid.set(x, y, Ball("red"))
    assert "pick up" in env.actions() and "go forward" not in env.actions()
    m.grid.set(x, y, Door("red", is_locked=True))
    assert "toggle" not in env.actions()  # locked, and no key carried
    m.carrying = Key("blue")
    assert "toggle" not in env.actions() and "drop" not in env.actions()  # wrong key; no room
    m.carrying = Key("red")
    assert "toggle" in env.actions()
    m.grid.set(x, y, None)
    assert env.actions() == ["turn left", "turn right", "go forward", "drop"]


def test_all_actions_lists_the_six_everywhere() -> None:
    env = BabyAIEnv(all_actions=True)
    env.reset(of_level("Open")[0])
    assert env.actions() == list(ACTION_NAMES)
