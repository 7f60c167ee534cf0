"""The paper's tables from a run's files: the headline per task type (Tables 1-2: success and
steps, with 95% intervals) and what each iteration's search yielded (|B|, |P|, pairs per task,
searched wins), for ``mctsep report RUN --tables``.

Why beside ``run_cmd.stage_table``: that table is one row a stage over all tasks, which is what a
run prints as it ends; a results README reports, as the paper does, where the gain comes from
(which task types) and what the search produced to train on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.table import Table

from mctsep.evaluate.tables import (
    columns_of,
    reward_cell,
    reward_ci_cell,
    success_ci_cell,
)
from mctsep.report.data import Run, load_run


def type_cell(group: dict[str, Any] | None, metric: str) -> str:
    """A stage's headline on one task type with its 95% interval: success rate (Wilson), or
    mean reward x 100 (normal) where the run's headline is the reward."""
    if not group:
        return "-"
    if metric == "reward":
        return f"{reward_cell(group)} ({reward_ci_cell(group)})"
    return f"{group['success_rate']:.2f} ({success_ci_cell(group)})"


def steps_cell(group: dict[str, Any] | None) -> str:
    """Mean steps over all tasks (a failure counts the cap) / over won tasks only."""
    if not group:
        return "-"
    won = group.get("steps_successes")
    return f"{group['steps_all']:.1f} / {'-' if won is None else f'{won:.1f}'}"


def _types(run: Run) -> list[str]:
    """The task types of the run's evaluations, in the environment's order."""
    types: list[str] = []
    for stage in run.evaluated():
        types += [t for t in columns_of(stage.report or {}) if t not in types]
    return types


def _by_type_table(run: Run, title: str, cell: Any) -> Table:
    """One row a stage; a type's column names its task count where the stages agree on it."""
    types = _types(run)
    table = Table(title=title)
    table.add_column("stage")
    for col in ("tasks", "all"):
        table.add_column(col, justify="right")
    for t in types:
        counts = {(s.report or {}).get("by_type", {}).get(t, {}).get("tasks")
                  for s in run.evaluated()}
        table.add_column(f"{t} ({counts.pop()})" if len(counts) == 1 else t, justify="right")
    for stage in run.evaluated():
        report = stage.report or {}
        by_type = report.get("by_type", {})
        table.add_row(stage.summary, str(report["overall"]["tasks"]), cell(report["overall"]),
                      *(cell(by_type.get(t)) for t in types))
    return table


def type_table(root: Path) -> Table:
    """Every evaluated stage's headline per task type, with 95% intervals (Table 1)."""
    run = load_run(root)
    what = ("mean reward x 100 (95% CI)" if run.metric == "reward"
            else "success rate (95% Wilson CI)")
    return _by_type_table(run, f"{what} per task type",
                          lambda g: type_cell(g, run.metric))


def steps_table(root: Path) -> Table:
    """Every evaluated stage's mean steps per task type: over all tasks / over won ones
    (Table 2; the paper does not say which of the two it reports)."""
    return _by_type_table(load_run(root), "steps per task type (all tasks / won tasks)",
                          steps_cell)


def search_table(root: Path) -> Table:
    """Each iteration's search: tasks searched, the search's own episode won, a success found
    anywhere in the tree, |B|, |P| and pairs per searched task (Table 3's data columns)."""
    run = load_run(root)
    table = Table(title="what each iteration's search yielded")
    for col in ("iteration", "tasks searched", "episode won", "success in tree", "|B|", "|P|",
                "pairs / task", "tree nodes / task"):
        table.add_column(col, justify="left" if col == "iteration" else "right")
    for it in run.iterations:
        rows = it.summary or []
        if it.index == 0 or not rows:
            continue
        n = len(rows)  # |B| and |P| as load_run counted them (summary.json, else the files)
        nodes = sum(int(r.get("nodes", 0)) for r in rows) / n
        table.add_row(str(it.index), str(n), str(sum(bool(r.get("won")) for r in rows)),
                      str(sum(bool(r.get("success_found")) for r in rows)),
                      "-" if it.b is None else str(it.b), "-" if it.p is None else str(it.p),
                      "-" if it.p is None else f"{it.p / n:.2f}", f"{nodes:.0f}")
    return table
