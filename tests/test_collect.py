"""Collection over tasks: trees on disk, B and P rows, resume, and B replayed on the real engine."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mctsep.collect import InProcessSearcher, collect, tree_name
from mctsep.config import PolicyConfig, SearchConfig, search_preset
from mctsep.envs.alfworld import AlfworldEnv
from mctsep.envs.base import Task
from mctsep.envs.registry import resolve_task
from mctsep.train.datasets import read_jsonl
from tests.search.fakes import TASK, FakeEnv, FakePolicy, PlanGuide

MISLEADING = {"go b": 2.0, "go a": 1.5, "take key": 3.0, "open door": 3.0}
FAKE_TASKS = [Task(f"fake/door-{i}", TASK.goal, TASK.task_type, "fake", "fake") for i in range(3)]


def run_fake(out: Path, stop_after: int | None = None) -> list:
    done = []

    def on_task(y) -> None:
        done.append(y)
        if stop_after is not None and len(done) == stop_after:
            raise KeyboardInterrupt  # as if the process were killed here

    search = SearchConfig(exclude_actions=())
    return collect(InProcessSearcher(FakeEnv(), FakePolicy(MISLEADING), search), FAKE_TASKS, search,
                   PolicyConfig(), out, on_task=on_task)


def test_rows_are_trl_formats_with_task_and_actions(tmp_path: Path) -> None:
    yields = run_fake(tmp_path)
    assert [y.task for y in yields] == [t.id for t in FAKE_TASKS]
    assert all(y.success_found and y.pairs > 0 for y in yields)
    sft, dpo = read_jsonl(tmp_path / "sft.jsonl"), read_jsonl(tmp_path / "dpo.jsonl")
    assert sft and dpo
    for row in sft:
        assert row["prompt"][0]["role"] == "system" and row["prompt"][-1]["role"] == "user"
        assert row["completion"] == [{"role": "assistant", "content": row["actions"][-1]}]
        assert "Candidate actions:" in row["prompt"][-1]["content"]
    for row in dpo:
        assert row["chosen"] != row["rejected"]
        assert row["chosen"][0]["role"] == row["rejected"][0]["role"] == "assistant"
        assert row["q_chosen"] > row["q_rejected"]
        assert row["task"] in {t.id for t in FAKE_TASKS}
    keys = [(r["task"], tuple(r["actions"])) for r in sft]
    assert len(keys) == len(set(keys))  # shared prefixes of B trajectories give one row


def test_interrupted_collection_resumes_without_redoing_tasks(tmp_path: Path) -> None:
    whole, broken = tmp_path / "whole", tmp_path / "broken"
    run_fake(whole)
    with pytest.raises(KeyboardInterrupt):
        run_fake(broken, stop_after=2)
    assert sorted(p.name for p in (broken / "trees").iterdir()) == sorted(
        tree_name(t) for t in FAKE_TASKS[:2]
    )
    assert not (broken / "sft.jsonl").exists()  # nothing half-written
    first = (broken / "trees" / tree_name(FAKE_TASKS[0])).read_text()
    yields = run_fake(broken)
    assert [y.resumed for y in yields] == [True, True, False]
    assert (broken / "trees" / tree_name(FAKE_TASKS[0])).read_text() == first
    for name in ("sft.jsonl", "dpo.jsonl", "trajectories.jsonl"):
        assert (broken / name).read_text() == (whole / name).read_text()


@pytest.mark.alfworld
def test_b_from_a_real_game_replays_to_won(alfworld_tasks, tmp_path: Path) -> None:
    task = next(t for t in alfworld_tasks.tasks("valid_train") if t.task_type == "Heat&Place")
    env = AlfworldEnv(max_steps=50)
    env.reset(task)
    plan = env.expert() or []
    cfg = search_preset("tiny", max_moves=len(plan) + 2, max_depth=4, simulations=4, c_puct=3.0)
    searcher = InProcessSearcher(env, PlanGuide(plan), cfg)
    (y,) = collect(searcher, [task], cfg, PolicyConfig(), tmp_path)
    assert y.won and y.success_found and y.pairs > 0
    assert env.hard_resets == 1  # the whole search ran on one engine, by restores
    rows = read_jsonl(tmp_path / "trajectories.jsonl")
    fresh = AlfworldEnv(max_steps=1000)
    for row in rows:
        fresh.reset(resolve_task(row["task"]))
        assert [fresh.step(a).won for a in row["actions"]][-1], row["actions"]
    tree = json.loads((tmp_path / "trees" / tree_name(task)).read_text())
    assert tree["nodes"][0]["observation"].startswith("-= Welcome to TextWorld, ALFRED! =-")
    for row in read_jsonl(tmp_path / "dpo.jsonl"):
        assert row["chosen"] != row["rejected"]
        assert row["chosen"][0]["content"] in row["prompt"][-1]["content"]  # a listed candidate
