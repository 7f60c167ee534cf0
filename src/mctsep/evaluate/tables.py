"""The evaluation's numbers and tables: success with Wilson intervals and steps, per task type.

Steps are reported two ways because the paper does not say which it uses: the mean over all
tasks (a failure counts the steps it took, i.e. the cap) and the mean over successes only.
Success rates carry Wilson 95% intervals: a split of 140 games has 13 to 35 per type.
Columns are the environment's task types (``EnvSpec.task_types``), recorded in eval.json.
Where the environment's headline is a reward (``EnvSpec.metric``: WebShop), the mean final
outcome reward x 100 leads, with a normal 95% interval, and success (reward 1) follows.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from mctsep.evaluate.episode import Episode

# --- statistics ---------------------------------------------------------------------------------


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% by default)."""
    if n == 0:
        return (0.0, 0.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_ci(values: Sequence[float], z: float = 1.96) -> tuple[float, float]:
    """Normal-approximation 95% interval of a mean (sample standard deviation), clipped to
    [0, 1]: WebShop's rewards lie there, and 200 test goals make the approximation fair."""
    n = len(values)
    if n == 0:
        return (0.0, 0.0)
    mean = sum(values) / n
    var = sum((v - mean) ** 2 for v in values) / (n - 1) if n > 1 else 0.0
    half = z * math.sqrt(var / n)
    return (max(0.0, mean - half), min(1.0, mean + half))


def _group(episodes: list[Episode]) -> dict[str, Any]:
    n = len(episodes)
    wins = [e for e in episodes if e.won]
    lo, hi = wilson(len(wins), n)
    rlo, rhi = mean_ci([e.progress for e in episodes])
    return {
        "tasks": n,
        "successes": len(wins),
        "success_rate": len(wins) / n if n else 0.0,
        "success_ci95": [lo, hi],
        "steps_all": sum(e.steps for e in episodes) / n if n else 0.0,
        "steps_successes": sum(e.steps for e in wins) / len(wins) if wins else None,
        "mean_progress": sum(e.progress for e in episodes) / n if n else 0.0,
        "progress_ci95": [rlo, rhi],
        "mapped_actions": sum(e.mapped for e in episodes),
    }


def summarise(
    episodes: list[Episode], meta: dict[str, Any], columns: Sequence[str] | None = None
) -> dict[str, Any]:
    """Overall and per-type numbers; ``columns`` orders the types (None: as they appear)."""
    order = list(columns) if columns is not None else []
    order += [t for t in dict.fromkeys(e.task_type for e in episodes) if t not in order]
    by_type = {
        name: _group([e for e in episodes if e.task_type == name])
        for name in order
        if any(e.task_type == name for e in episodes)
    }
    return {"meta": meta, "columns": order, "overall": _group(episodes), "by_type": by_type}


def columns_of(report: dict[str, Any]) -> list[str]:
    """The task-type columns of a report (older eval.json files: its by_type keys, in order)."""
    return list(report.get("columns") or report["by_type"])


# --- tables -----------------------------------------------------------------------------------

def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


METRICS = ("success", "reward")


def metric_of(report: dict[str, Any], default: str = "success") -> str:
    """The headline an eval.json names in ``meta.metric`` ("success" or "reward"), or
    ``default`` where it names none: files written before meta carried it, or damaged ones."""
    meta = report.get("meta")
    metric = meta.get("metric") if isinstance(meta, dict) else None
    return metric if metric in METRICS else default


def reward_cell(group: dict[str, Any]) -> str:
    """Mean final reward x 100, one decimal: how WebShop's peers print their score."""
    value = group.get("mean_progress")
    return _fmt(None if value is None else 100 * value, 1)


def reward_ci_cell(group: dict[str, Any]) -> str:
    """The normal 95% interval of the mean reward, x 100 ("-" in files written without it)."""
    if "progress_ci95" not in group:
        return "-"
    lo, hi = group["progress_ci95"]
    return f"{100 * lo:.1f}-{100 * hi:.1f}"


def success_ci_cell(group: dict[str, Any]) -> str:
    """The Wilson 95% interval of the success rate."""
    lo, hi = group["success_ci95"]
    return f"{lo:.2f}-{hi:.2f}"


REWARD_COLUMNS = ("reward x 100", "95% CI (reward)")  # before success where the headline is one


def summary_columns(reward: bool) -> tuple[str, ...]:
    """The evaluation columns of a run's summary table (``mctsep run``'s printed table, the
    report's demo table): one stage a row, reward's columns leading where it is the headline."""
    return ("stage", "tasks", *(REWARD_COLUMNS if reward else ()), "success", "95% CI",
            "steps (all)", "steps (won)")


def summary_cells(overall: dict[str, Any], reward: bool, has_reward: bool = True) -> list[str]:
    """A stage's cells under ``summary_columns(reward)`` after its name. ``has_reward`` False:
    a stage whose own headline is not the reward shows "-" under the reward columns."""
    won = overall.get("steps_successes")
    lead = [reward_cell(overall), reward_ci_cell(overall)] if has_reward else ["-", "-"]
    return [str(overall["tasks"]), *(lead if reward else ()), f"{overall['success_rate']:.2f}",
            success_ci_cell(overall), f"{overall['steps_all']:.1f}",
            "-" if won is None else f"{won:.1f}"]


def markdown_table(report: dict[str, Any]) -> str:
    """Success rate and steps per task type, in the paper's column order, with 95% intervals."""
    types = columns_of(report)
    cols = ["All", *types]
    groups = [report["overall"], *(report["by_type"].get(t) for t in types)]
    head = "| | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols) + "\n"

    def row(name: str, cell: Callable[[dict[str, Any]], str]) -> str:
        return f"| {name} | " + " | ".join(cell(g) if g else "-" for g in groups) + " |\n"

    meta = report.get("meta", {})
    title = ", ".join(f"{k} {v}" for k, v in meta.items() if v is not None)
    out = f"**Evaluation** ({title}; one attempt per task)\n\n" if title else ""
    out += head
    out += row("tasks", lambda g: str(g["tasks"]))
    if metric_of(report) == "reward":  # WebShop's score: mean final reward x 100, as peers
        out += row("mean reward x 100", reward_cell)
        out += row("95% CI (reward)", reward_ci_cell)
    out += row("success rate", lambda g: _fmt(g["success_rate"]))
    out += row("95% CI", success_ci_cell)
    out += row("steps (all tasks)", lambda g: _fmt(g["steps_all"], 1))
    out += row("steps (successes)", lambda g: _fmt(g["steps_successes"], 1))
    return out


def comparison_table(
    report: dict[str, Any],
    label: str,
    published: Sequence[dict[str, Any]] = (),
    published_split: str = "",
) -> str:
    """Our measured row next to published rows (``EnvSpec.published``), each with split, model,
    attempts and step cap: ours as the report's metadata says they ran, theirs as the source
    states them (a published row without ``step_cap`` says "not stated")."""
    types = columns_of(report)
    cols = ["All", *types]
    meta = report.get("meta", {})
    out = ("| method | model | split | attempts | step cap | metric | " + " | ".join(cols)
           + " |\n")
    out += "|---|---|---|---|---|---|" + "---|" * len(cols) + "\n"
    ours = [report["overall"], *(report["by_type"].get(t) for t in types)]
    cap, attempts = meta.get("max_steps", "?"), meta.get("attempts", 1)
    # (label, key in our groups, key in a published row, scale, digits)
    metrics = [("success", "success_rate", "success", 1, 2),
               ("steps (all)", "steps_all", "steps", 1, 1),
               ("steps (won)", "steps_successes", None, 1, 1)]
    if metric_of(report) == "reward":
        metrics.insert(0, ("reward x 100", "mean_progress", "reward", 100, 1))
    for metric, key, _, scale, digits in metrics:
        cells = [_fmt(None if g[key] is None else scale * g[key], digits) if g else "-"
                 for g in ours]
        out += (f"| {label} | {meta.get('model', '?')} | {meta.get('split', '?')} "
                f"({report['overall']['tasks']} tasks) | {attempts} | {cap} | {metric} | "
                + " | ".join(cells) + " |\n")
    for paper in published:
        for metric, _, published_key, scale, digits in metrics:
            values = paper.get(published_key) if published_key else None
            if values is None:
                continue
            cells = [_fmt(None if v is None else scale * v, digits) for v in values]
            out += (f"| {paper['method']} | {paper['model']} | {published_split} | "
                    f"{paper['attempts']} | {paper.get('step_cap', 'not stated')} | {metric} | "
                    + " | ".join(cells) + " |\n")
    return out
