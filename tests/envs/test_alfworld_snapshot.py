"""Fast restore must be indistinguishable from straight play and from reset + replay.

From many states of real games (random walks), restore and re-apply: the observations,
admissible commands, won flags and progress must be identical to what the engine produced the
first time, and to what a second engine produces by reset + replay of the action prefix.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import pytest

from mctsep.envs.alfworld import PAPER_TASK_TYPES, AlfworldEnv, AlfworldTasks
from mctsep.envs.base import Snapshot, Task

pytestmark = pytest.mark.alfworld


@dataclass
class Frame:
    snapshot: Snapshot
    actions: list[str]
    observation: str
    won: bool
    progress: float


def random_walk(env: AlfworldEnv, task: Task, length: int, rng: random.Random) -> list[Frame]:
    """Straight play with a snapshot at every state; biased toward state-changing commands."""
    obs = env.reset(task)
    frames = [Frame(env.snapshot(), env.actions(), obs, False, 0.0)]
    plan = env.expert() or []
    for i in range(length):
        options = [a for a in env.actions() if a not in ("look", "inventory", "help")]
        # Follow the expert half of the time so walks reach deep, goal-relevant states.
        action = plan[i] if i < len(plan) and rng.random() < 0.5 else rng.choice(options)
        if rng.random() < 0.05:
            action = "jump over the table"  # a command that changes nothing
        step = env.step(action)
        frame = Frame(env.snapshot(), env.actions(), step.observation, step.won, step.progress)
        frames.append(frame)
        if step.done:
            break
    return frames


def sample_tasks(tasks: AlfworldTasks) -> list[Task]:
    per_type: dict[str, list[Task]] = {}
    for task in tasks.tasks("valid_seen"):
        per_type.setdefault(task.task_type, []).append(task)
    return [per_type[name][len(per_type[name]) // 2] for name in PAPER_TASK_TYPES]


def test_restore_reproduces_straight_play(alfworld_tasks: AlfworldTasks) -> None:
    rng = random.Random(7)
    env = AlfworldEnv()
    checked = 0
    for task in sample_tasks(alfworld_tasks):
        frames = random_walk(env, task, 16, rng)
        for _ in range(8):
            k = rng.randrange(len(frames))
            env.restore(frames[k].snapshot)
            assert env.actions() == frames[k].actions
            # Re-apply the original continuation: the engine must say exactly the same things.
            for j in range(k + 1, len(frames)):
                action = frames[j].snapshot.actions[-1]
                step = env.step(action)
                assert step.observation == frames[j].observation, (task.id, k, j)
                assert step.won == frames[j].won and step.progress == frames[j].progress
                assert env.actions() == frames[j].actions
                checked += 1
    assert env.hard_resets == len(PAPER_TASK_TYPES)  # restores never fell back to replay
    assert checked > 60


def test_restore_then_branch_matches_reset_and_replay(alfworld_tasks: AlfworldTasks) -> None:
    rng = random.Random(11)
    fast, slow = AlfworldEnv(), AlfworldEnv()
    for task in sample_tasks(alfworld_tasks)[::2]:
        frames = random_walk(fast, task, 10, rng)
        for _ in range(2):
            k = rng.randrange(len(frames))
            fast.restore(frames[k].snapshot)
            slow.restore(Snapshot(task, frames[k].snapshot.actions))  # no payload: replay
            assert fast.actions() == slow.actions()
            for _ in range(6):  # a new branch neither engine has seen
                options = fast.actions()
                action = rng.choice(options)
                a, b = fast.step(action), slow.step(action)
                assert a == b
                assert fast.actions() == slow.actions()
                if a.done:
                    break


def test_snapshot_from_another_game_falls_back_to_replay(alfworld_tasks: AlfworldTasks) -> None:
    env = AlfworldEnv()
    first, second = alfworld_tasks.tasks("valid_seen")[:2]
    env.reset(first)
    plan = env.expert() or []
    for action in plan[:2]:
        env.step(action)
    snap, expected = env.snapshot(), env.actions()
    env.reset(second)
    env.restore(snap)  # the payload belongs to an older engine epoch: must replay, not crash
    assert env.task == first and env.actions() == expected
    assert env.step(plan[2]).observation
