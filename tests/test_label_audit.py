"""The planner audit of preference labels, on real ALFWorld games."""

from __future__ import annotations

import gzip
import json
import time
from pathlib import Path

import pytest

from mctsep.analysis.label_audit import (
    PairAudit,
    audit_pairs,
    by_q_gap,
    counts,
    from_json,
    oracle_accuracy,
    to_json,
)
from mctsep.cli.app import main
from mctsep.envs.alfworld import AlfworldEnv, AlfworldTasks
from mctsep.envs.base import EnvError, Task

pytestmark = pytest.mark.alfworld


def _task(tasks: AlfworldTasks) -> Task:
    return tasks.tasks("valid_seen")[0]


def _started(env: AlfworldEnv, tasks: AlfworldTasks) -> tuple[Task, list[str]]:
    """The first valid_seen task, reset, and the engine's expert plan from its start."""
    task = _task(tasks)
    env.reset(task)
    return task, env.expert() or []


def _row(task: Task, actions: list[str], chosen: str, rejected: str, q: float = 0.5) -> dict:
    return {"task": task.id, "actions": actions, "prompt": [],
            "chosen": [{"role": "assistant", "content": chosen}],
            "rejected": [{"role": "assistant", "content": rejected}],
            "q_chosen": q, "q_rejected": 0.0, "n_chosen": 2, "n_rejected": 1}


def test_planner_steps_count_down_along_the_expert_plan(
    alfworld_env: AlfworldEnv, alfworld_tasks: AlfworldTasks
) -> None:
    task, plan = _started(alfworld_env, alfworld_tasks)
    seen = [alfworld_env.planner_steps()]
    for action in plan:
        alfworld_env.step(action)
        seen.append(alfworld_env.planner_steps())
    assert seen == list(range(len(plan), -1, -1))


def test_fast_restore_still_matches_replay_after_planning(
    alfworld_env: AlfworldEnv, alfworld_tasks: AlfworldTasks
) -> None:
    task, plan = _started(alfworld_env, alfworld_tasks)
    first = plan[0]
    alfworld_env.step(first)
    snap = alfworld_env.snapshot()
    alfworld_env.planner_steps()
    alfworld_env.step(alfworld_env.actions()[0])
    alfworld_env.planner_steps()
    alfworld_env.restore(snap)
    fast = (alfworld_env.actions(), alfworld_env.planner_steps())
    alfworld_env.replay(task, [first])
    assert (alfworld_env.actions(), alfworld_env.planner_steps()) == fast


def test_verdicts_follow_the_plan_lengths(
    alfworld_env: AlfworldEnv, alfworld_tasks: AlfworldTasks
) -> None:
    task, plan = _started(alfworld_env, alfworld_tasks)
    idle = "inventory"  # changes nothing: the plan stays as long as before
    rows = [_row(task, [], plan[0], idle), _row(task, [], idle, plan[0], q=0.05),
            _row(task, plan[:1], "look", idle)]
    audits = audit_pairs(alfworld_env, {task.id: task}, rows)
    assert [a.verdict for a in audits] == ["agree", "disagree", "tie"]
    assert (audits[0].plan_chosen, audits[0].plan_rejected) == (len(plan) - 1, len(plan))
    assert counts(audits) == {"pairs": 3, "agree": 1, "disagree": 1, "tie": 1,
                              "undecided": 0, "agreement": 0.5}
    kept = {r["margin"]: r["pairs"] for r in by_q_gap(audits, (0.0, 0.1))}
    assert kept == {0.0: 3, 0.1: 2}


def test_the_time_limited_planner_gives_the_in_process_verdicts(
    alfworld_env: AlfworldEnv, alfworld_tasks: AlfworldTasks
) -> None:
    task, plan = _started(alfworld_env, alfworld_tasks)
    rows = [_row(task, [], plan[0], "inventory"), _row(task, plan[:1], "look", plan[1]),
            _row(task, plan[:2], plan[2], "inventory")]
    in_process = audit_pairs(alfworld_env, {task.id: task}, rows)
    forked = audit_pairs(alfworld_env, {task.id: task}, rows, plan_seconds=60)
    assert forked == in_process
    assert not any(a.undecided for a in forked)
    # the children planned on copies: this process's game still plays the plan out
    alfworld_env.reset(task)
    assert [alfworld_env.step(a).won for a in plan][-1]


def test_a_plan_past_the_time_limit_leaves_the_pair_undecided(
    alfworld_env: AlfworldEnv, alfworld_tasks: AlfworldTasks, monkeypatch: pytest.MonkeyPatch
) -> None:
    task, plan = _started(alfworld_env, alfworld_tasks)

    def stuck() -> int:  # what fast-downward does on the reference run's worst kitchen
        time.sleep(120)
        return 1

    monkeypatch.setattr(alfworld_env, "steps_to_goal", stuck)
    audits = audit_pairs(alfworld_env, {task.id: task}, [_row(task, [], plan[0], "inventory")],
                         plan_seconds=0.5)
    assert audits[0].verdict == "undecided"
    assert (audits[0].plan_chosen, audits[0].plan_rejected) == (None, None)
    assert counts(audits) == {"pairs": 1, "agree": 0, "disagree": 0, "tie": 0, "undecided": 1,
                              "agreement": None}
    assert from_json(to_json(audits)[0]) == audits[0]


def test_an_unreachable_goal_loses_to_any_plan() -> None:
    base = dict(task="t", depth=0, chosen="a", rejected="b", q_chosen=1.0, q_rejected=0.0,
                n_rejected=1)
    assert PairAudit(**base, plan_chosen=5, plan_rejected=None).verdict == "agree"
    assert PairAudit(**base, plan_chosen=None, plan_rejected=5).verdict == "disagree"
    assert PairAudit(**base, plan_chosen=None, plan_rejected=None).verdict == "tie"


def test_oracle_accuracy_scores_the_policy_on_decided_pairs_only() -> None:
    base = dict(task="t", depth=0, chosen="a", rejected="b", q_chosen=1.0, q_rejected=0.0,
                n_rejected=1)
    audits = [PairAudit(**base, plan_chosen=1, plan_rejected=2),   # agree
              PairAudit(**base, plan_chosen=3, plan_rejected=2),   # disagree
              PairAudit(**base, plan_chosen=2, plan_rejected=2)]   # tie: not scored
    # the policy prefers chosen in rows 1 and 3: right on the first, wrong on the second
    assert oracle_accuracy(audits, [1.0, 0.5, 2.0]) == {"decided": 2, "right": 1,
                                                       "accuracy": 0.5}
    assert oracle_accuracy(audits, [1.0, -0.5, -2.0])["right"] == 2
    with pytest.raises(ValueError, match="same rows"):
        oracle_accuracy(audits, [1.0])


def test_rows_that_do_not_replay_are_named(
    alfworld_env: AlfworldEnv, alfworld_tasks: AlfworldTasks
) -> None:
    task = _task(alfworld_tasks)
    with pytest.raises(EnvError, match="no split"):
        audit_pairs(alfworld_env, {}, [_row(task, [], "look", "inventory")])
    with pytest.raises(EnvError, match="'fly to the moon' is not admissible"):
        audit_pairs(alfworld_env, {task.id: task}, [_row(task, ["fly to the moon"], "a", "b")])


def _first_task_and_plan(
    alfworld_data: Path, alfworld_tasks: AlfworldTasks, alfworld_env: AlfworldEnv,
    monkeypatch: pytest.MonkeyPatch,
) -> tuple[Task, list[str]]:
    """The CLI tests' setup: the command finds the games through ALFWORLD_DATA; the first
    task and its expert plan give rows the planner can replay."""
    monkeypatch.setenv("ALFWORLD_DATA", str(alfworld_data))
    return _started(alfworld_env, alfworld_tasks)


def test_audit_command_writes_verdicts(
    alfworld_data: Path, alfworld_tasks: AlfworldTasks, alfworld_env: AlfworldEnv,
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    task, plan = _first_task_and_plan(alfworld_data, alfworld_tasks, alfworld_env, monkeypatch)
    pairs = tmp_path / "dpo.jsonl.gz"
    with gzip.open(pairs, "wt") as fh:
        fh.write(json.dumps(_row(task, [], plan[0], "inventory")) + "\n")
    out = tmp_path / "audit.json"
    preference = tmp_path / "preference.json"
    preference.write_text(json.dumps({"before": {"row_gaps": [-1.0]},
                                      "after": {"row_gaps": [2.0]}}))
    assert main(["audit", str(pairs), "--out", str(out), "--preference", str(preference)]) == 0
    data = json.loads(out.read_text())
    assert data["overall"]["agree"] == 1
    assert data["rows"][0]["verdict"] == "agree"
    assert data["oracle_accuracy"]["before"]["right"] == 0
    assert data["oracle_accuracy"]["after"]["right"] == 1
    assert "agreement" in capsys.readouterr().out
    preference.write_text(json.dumps({"before": {"row_gaps": [1.0, 2.0]}}))
    assert main(["audit", str(pairs), "--preference", str(preference)]) == 2
    assert "same iteration's dpo_heldout.jsonl" in capsys.readouterr().err


def test_audit_command_names_a_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["audit", str(tmp_path / "nope.jsonl")]) == 2
    assert "pass a dpo.jsonl written by `mctsep search`" in capsys.readouterr().err


def test_a_killed_audit_resumes_from_its_partial_verdicts(
    alfworld_data: Path, alfworld_tasks: AlfworldTasks, alfworld_env: AlfworldEnv,
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    task, plan = _first_task_and_plan(alfworld_data, alfworld_tasks, alfworld_env, monkeypatch)
    rows = [_row(task, [], plan[0], "inventory"), _row(task, [plan[0]], plan[1], "inventory")]
    pairs = tmp_path / "dpo.jsonl"
    pairs.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "audit.json"
    partial = tmp_path / "audit.json.partial.jsonl"
    # the first row's verdict as a killed attempt appended it, with plan lengths the planner
    # would never give (so a verdict asked again would differ), then a line torn by the kill
    kept = {"task": task.id, "depth": 0, "chosen": plan[0], "rejected": "inventory",
            "q_chosen": 0.5, "q_rejected": 0.0, "n_rejected": 1, "plan_chosen": 99,
            "plan_rejected": 98, "verdict": "disagree"}
    partial.write_text(json.dumps(kept) + "\n" + '{"task": "half')
    assert main(["audit", str(pairs), "--out", str(out)]) == 0
    assert "resuming: 1 of 2 verdicts" in capsys.readouterr().out
    got = json.loads(out.read_text())["rows"]
    assert got[0]["plan_chosen"] == 99 and got[0]["verdict"] == "disagree"  # not asked again
    assert got[1]["verdict"] == "agree" and got[1]["plan_chosen"] == len(plan) - 2
    assert not partial.exists()  # the finished audit leaves only its verdicts

    # verdicts of other rows are refused, not mixed in
    partial.write_text(json.dumps({**kept, "chosen": "go to the moon"}) + "\n")
    assert main(["audit", str(pairs), "--out", str(out)]) == 2
    assert "delete them to audit these rows from the start" in capsys.readouterr().err
