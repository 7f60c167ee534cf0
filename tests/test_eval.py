"""Single-attempt evaluation: episodes, resume, the paper-layout tables, Wilson intervals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mctsep.envs.alfworld import PAPER_ROWS, PAPER_SPLIT, PAPER_TASK_TYPES, AlfworldEnv
from mctsep.envs.base import Task
from mctsep.evaluate import comparison_table, evaluate, markdown_table, play, wilson
from tests.search.fakes import TASK, FakeEnv, FakePolicy, PlanGuide

GOOD = {"go a": 3.0, "take key": 3.0, "open door": 3.0}
TASKS = [
    Task("fake/a", TASK.goal, "Pick&Place", "fake", "fake"),
    Task("fake/b", TASK.goal, "Heat&Place", "fake", "fake"),
    Task("fake/c", TASK.goal, "Heat&Place", "fake", "fake"),
]


def test_wilson_interval_known_values() -> None:
    lo, hi = wilson(7, 10)
    assert lo == pytest.approx(0.3968, abs=1e-3) and hi == pytest.approx(0.8922, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == pytest.approx(1.0)
    assert wilson(0, 0) == (0.0, 0.0)


def test_play_is_greedy_and_stops_at_the_cap() -> None:
    won = play(FakeEnv(), FakePolicy(GOOD), TASK)
    assert won.won and won.actions == ["go a", "take key", "open door"] and won.steps == 3
    stuck = play(FakeEnv(), FakePolicy({"look": 9.0}), TASK, max_steps=5)
    assert not stuck.won and stuck.steps == 5 and stuck.progress == 0.0


def test_report_counts_steps_over_all_tasks_and_over_successes(tmp_path: Path) -> None:
    class Mixed(FakePolicy):  # wins the Pick&Place task, loops on "look" elsewhere
        def act(self, state, candidates):
            self.weights = GOOD if self.current == "Pick&Place" else {"look": 9.0}
            return super().act(state, candidates)

    policy = Mixed()
    env = FakeEnv()
    report = {}
    for task in TASKS:  # the task type decides the scripted behaviour
        policy.current = task.task_type
        report = evaluate(TASKS[: TASKS.index(task) + 1], env, policy, tmp_path, max_steps=4,
                          columns=PAPER_TASK_TYPES)
    overall = report["overall"]
    assert overall["tasks"] == 3 and overall["successes"] == 1
    assert overall["steps_all"] == pytest.approx((3 + 4 + 4) / 3)
    assert overall["steps_successes"] == 3
    assert report["by_type"]["Heat&Place"]["success_rate"] == 0.0
    table = markdown_table(report)
    assert "| success rate | 0.33 | 1.00 | - | 0.00 |" in table
    assert "Pick-2&Place" in table.splitlines()[0] or "Pick-2&Place" in table
    assert json.loads((tmp_path / "eval.json").read_text()) == report


def test_interrupted_evaluation_resumes(tmp_path: Path) -> None:
    calls: list[bool] = []
    evaluate(TASKS[:2], FakeEnv(), FakePolicy(GOOD), tmp_path)
    report = evaluate(TASKS, FakeEnv(), FakePolicy(GOOD), tmp_path,
                      on_episode=lambda e, resumed: calls.append(resumed))
    assert calls == [True, True, False]
    assert report["overall"]["successes"] == 3
    assert len(list((tmp_path / "episodes").iterdir())) == 3


def test_comparison_table_states_split_model_and_attempts(tmp_path: Path) -> None:
    report = evaluate(TASKS, FakeEnv(), FakePolicy(GOOD), tmp_path,
                      meta={"model": "tiny", "split": "valid_seen"})
    table = comparison_table(report, "mctsep", PAPER_ROWS, PAPER_SPLIT)
    # the split, task count, attempts and step cap that ran, from the report's metadata
    assert "| mctsep | tiny | valid_seen (3 tasks) | 1 | 50 | success |" in table
    assert "| 1 | 50 | steps (all) |" in table and "| 1 | 50 | steps (won) |" in table
    assert "Reflexion" in table and "several" in table and "valid_unseen (134" in table
    assert "| not stated | success |" in table  # the paper states no step cap
    capped = evaluate(TASKS, FakeEnv(), FakePolicy(GOOD), tmp_path / "capped", max_steps=7,
                      meta={"model": "tiny", "split": "valid_seen"})
    assert capped["meta"]["max_steps"] == 7 and capped["meta"]["attempts"] == 1
    assert "| 1 | 7 | success |" in comparison_table(capped, "mctsep", PAPER_ROWS, PAPER_SPLIT)


@pytest.mark.alfworld
def test_evaluation_on_real_games(alfworld_tasks, tmp_path: Path) -> None:
    tasks = alfworld_tasks.tasks("valid_seen")[:2]
    env = AlfworldEnv()
    for task in tasks:
        env.reset(task)
        episode = play(env, PlanGuide(env.expert() or []), task)
        assert episode.won and episode.steps == len(env.expert() or [])
    report = evaluate(tasks, env, FakePolicy({"look": 9.0}), tmp_path, max_steps=3)
    assert report["overall"]["successes"] == 0 and report["overall"]["steps_all"] == 3


def test_free_form_replies_are_mapped_to_admissible_commands_and_counted() -> None:
    class Chatty(FakePolicy):
        replies = iter(["Go to A.", "take key", "open the door please"])

        def generate(self, state, max_new_tokens=None) -> str:
            return next(self.replies)

    episode = play(FakeEnv(), Chatty(), TASK, decode="generate")
    assert episode.actions == ["go a", "take key", "open door"] and episode.won
    assert episode.mapped == 2  # "take key" was already a command


def test_episodes_delivered_out_of_order_are_reported_in_task_order(tmp_path: Path) -> None:
    """Workers deliver episodes as they finish; the report and files follow the tasks."""
    from mctsep.evaluate.episode import Played

    class Backwards:  # plays here, delivers last-first, as a pool's fastest worker might
        def run(self, tasks, deliver):
            for task in reversed(tasks):
                deliver(task, Played(play(FakeEnv(), FakePolicy(GOOD), task, 4), "float32"), 1)
            return []

    report = evaluate(TASKS, None, None, tmp_path, max_steps=4, workers=Backwards())
    assert report["columns"] == ["Pick&Place", "Heat&Place"]  # as the tasks, not as delivered
    assert report["overall"]["tasks"] == report["overall"]["successes"] == 3
    assert report["meta"]["dtype"] == "float32"
    assert sorted(p.stem for p in (tmp_path / "episodes").iterdir()) == ["fake__a", "fake__b",
                                                                         "fake__c"]
    with pytest.raises(ValueError, match="needs env and policy, or workers"):
        evaluate(TASKS, FakeEnv(), None, tmp_path / "none")
