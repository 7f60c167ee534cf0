"""`mctsep report RUN --tables`'s per-type and search tables, from synthetic run folders written
with the project's own writers (tests/report/runs.py)."""

from __future__ import annotations

import json
from pathlib import Path

from mctsep.cli.app import main
from mctsep.cli.paper_tables import search_table, steps_table, type_table
from mctsep.core.layout import RunLayout
from mctsep.envs.alfworld import PAPER_TASK_TYPES
from tests.cli.test_run_cmd import rows
from tests.report.runs import TASKS_PER_TYPE, full_run, shop_report, shop_run


def test_success_per_task_type_with_wilson_intervals(tmp_path: Path) -> None:
    table = type_table(full_run(tmp_path / "run"))
    headers = [str(c.header) for c in table.columns]
    assert headers == ["stage", "tasks", "all",
                       *(f"{t} ({TASKS_PER_TYPE})" for t in PAPER_TASK_TYPES)]
    got = rows(table)
    assert [r["stage"] for r in got] == ["base model", "after expert SFT",
                                         "after MCTS-EP iteration 1"]
    # after expert SFT: 9 of 18 won, the first 9 tasks, i.e. the first three types
    expert = got[1]
    assert expert["all"].startswith("0.50 (") and expert["tasks"] == "18"
    assert expert[headers[3]] == "1.00 (0.44-1.00)"  # 3 of 3: Wilson's lower bound is 0.44
    assert expert[headers[-1]] == "0.00 (0.00-0.56)"


def test_steps_per_task_type_over_all_and_over_won(tmp_path: Path) -> None:
    root = full_run(tmp_path / "run")
    got = rows(steps_table(root))
    report = json.loads((RunLayout(root).eval(0) / "eval.json").read_text())
    pick = report["by_type"][PAPER_TASK_TYPES[0]]
    cell = got[1][f"{PAPER_TASK_TYPES[0]} ({TASKS_PER_TYPE})"]
    assert cell == f"{pick['steps_all']:.1f} / {pick['steps_successes']:.1f}"
    assert got[1][f"{PAPER_TASK_TYPES[-1]} ({TASKS_PER_TYPE})"] == "50.0 / -"  # none won


def test_a_reward_run_shows_reward_per_category(tmp_path: Path) -> None:
    got = rows(type_table(shop_run(tmp_path / "run")))
    final = shop_report("iter_1")
    beauty = final["by_type"]["beauty"]
    lo, hi = beauty["progress_ci95"]
    assert got[-1]["beauty (2)"] == (f"{100 * beauty['mean_progress']:.1f} "
                                     f"({100 * lo:.1f}-{100 * hi:.1f})")


def test_the_search_table_counts_each_iterations_yield(tmp_path: Path) -> None:
    root = full_run(tmp_path / "run")
    got = rows(search_table(root))
    assert [r["iteration"] for r in got] == ["1", "2"]
    summary = json.loads((RunLayout(root).search(1) / "summary.json").read_text())
    first = got[0]
    assert first["tasks searched"] == str(len(summary))
    assert first["episode won"] == str(sum(r["won"] for r in summary))
    assert first["success in tree"] == str(sum(r["success_found"] for r in summary))
    p = sum(r["pairs"] for r in summary)
    assert first["|P|"] == str(p) and first["pairs / task"] == f"{p / len(summary):.2f}"


def test_report_tables_prints_them_all(tmp_path: Path, capsys) -> None:
    root = full_run(tmp_path / "run")
    assert main(["report", str(root), "--tables"]) == 0
    out = capsys.readouterr().out
    for title in ("success rate (95% Wilson CI) per task type", "steps per task type",
                  "what each iteration's search yielded", "wall time per stage"):
        assert title in out
