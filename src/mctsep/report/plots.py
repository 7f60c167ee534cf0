"""The report's figures: PNGs drawn with matplotlib's Agg canvas, one file per figure.

``matplotlib.figure.Figure`` is used directly (never pyplot), so drawing touches no global
backend or figure registry: the report can run inside a training process, a test, or a
headless CI box. A figure whose data is absent is not drawn; its ``Plot`` carries the reason,
which the page prints in its place.
"""

from __future__ import annotations

import io
import math
import os
import tempfile
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mctsep.report.data import Iteration, Run, Stage, log_series

COLOURS = ["#2f6fdb", "#e8710a", "#1f8a4c", "#b42318", "#7b4fd1", "#8a6400", "#0e7c86",
           "#c2185b", "#5d6b82", "#3b9c3b"]


@dataclass(frozen=True)
class Plot:
    """A drawn figure (``path`` set) or a skipped one (``path`` None, ``note`` says why)."""

    key: str
    title: str
    path: Path | None
    note: str


def colour(i: int) -> str:
    return COLOURS[i % len(COLOURS)]


def save_png(fig: Figure, path: Path) -> None:
    """Write the figure atomically (temp file + rename), like every other file of a run."""
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, facecolor="white")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(buf.getvalue())
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600; the report's images are for sharing
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _figure(panels: int, height: float = 3.8) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(11.2, height), layout="constrained")
    axes = fig.subplots(1, panels, squeeze=False)[0]
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.spines[["top", "right"]].set_visible(False)
    return fig, list(axes)


def _empty(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="#667085")
    ax.set_xticks([])
    ax.set_yticks([])


# --- the figures -----------------------------------------------------------------------------


def eval_plot(run: Run, out: Path) -> Plot:
    """Success rate (Wilson 95% error bars) and average steps per stage; where the run's
    headline is a reward (WebShop), the mean reward x 100 (normal 95% error bars) leads."""
    reward = run.metric == "reward"
    title = ("Reward, success rate and steps per stage" if reward
             else "Success rate and steps per stage")
    stages = run.evaluated()
    if not stages:
        return Plot("eval", title, None, "No evaluation yet (eval_base/eval.json, "
                    "iter_<i>/eval/eval.json): success and steps plot skipped.")
    caption = "Error bars: Wilson 95% interval of the success rate."
    if reward:
        caption = ("Error bars: normal 95% interval of the mean reward, Wilson 95% interval of "
                   "the success rate.")
    return _done(eval_figure(run, stages), out, "eval", title, caption)


def eval_figure(run: Run, stages: list[Stage]) -> Figure:
    """[reward,] success and steps panels, one point per stage (``stages``: all evaluated)."""
    reward = run.metric == "reward"
    fig, axes = _figure(3, 4.2) if reward else _figure(2)
    x = list(range(len(stages)))
    overall = [s.report["overall"] for s in stages]  # type: ignore[index]
    rows, split = run.published()
    paper = next((r for r in rows if r["method"].startswith("MCTS-EP")), None)
    if reward:
        _reward_panel(axes[0], x, overall, paper, split)
    _success_panel(axes[-2], x, overall, paper, split)
    _steps_panel(axes[-1], x, overall, paper)
    # Three panels, or more stages than four (the ablations' rows), leave each stage a narrower
    # column: shorter lines, smaller type.
    crowded = reward or len(stages) > 4
    labels = [_tick(s.label, 10 if crowded else None) for s in stages]
    small = {"fontsize": 8} if crowded else {}
    for ax in axes:
        ax.set_xticks(x, labels, **small)
        ax.set_xlim(-0.4, len(x) - 0.6)
        ax.legend(fontsize=8.5, loc="best")
    return fig


def _tick(label: str, width: int | None = None) -> str:
    """A stage's label on its axis: one line per part ("iter_1", "after SFT on B", "(w/o DPO)"),
    each wrapped at ``width`` characters, so neighbouring labels do not run into each other."""
    parts = label.replace(" after ", "\nafter ").replace(" (", "\n(").split("\n")
    if width is not None:
        parts = [line for part in parts for line in textwrap.wrap(part, width)]
    return "\n".join(parts)


def _paper_value(paper: dict[str, Any] | None, key: str) -> float | None:
    """The paper row's overall ("All") value of ``key``; None where it publishes none."""
    values = (paper or {}).get(key)
    return values[0] if values and values[0] is not None else None


def _interval(values: list[float], ci: list[list[float]]) -> list[list[float]]:
    """Error bar lengths below and above each value, for ``Axes.errorbar``."""
    return [[max(0.0, v - c[0]) for v, c in zip(values, ci, strict=True)],
            [max(0.0, c[1] - v) for v, c in zip(values, ci, strict=True)]]


def _reward_panel(ax: Axes, x: list[int], overall: list[dict[str, Any]],
                  paper: dict[str, Any] | None, split: str) -> None:
    """WebShop's score as its peers print it, beside the paper's MCTS-EP reward."""
    reward = [100 * g.get("mean_progress", 0.0) for g in overall]
    ci = [[100 * c for c in g["progress_ci95"]] if g.get("progress_ci95") else [r, r]
          for g, r in zip(overall, reward, strict=True)]
    ax.errorbar(x, reward, yerr=_interval(reward, ci), fmt="o-", color=colour(4), capsize=5,
                lw=2, ms=7, label="this run (normal 95% CI)")
    for xi, r in zip(x, reward, strict=True):
        ax.annotate(f"{r:.1f}", (xi, r), textcoords="offset points", xytext=(12, -4),
                    fontsize=8.5, va="center")
    published = _paper_value(paper, "reward")
    if published is not None:
        ax.axhline(100 * published, ls="--", color="#667085", lw=1,
                   label=f"paper MCTS-EP ({100 * published:.1f}, {split.split()[0]})")
    ax.set_ylim(-2, 105)
    ax.set_ylabel("mean reward x 100")
    ax.set_title("Mean final reward x 100 (one attempt)")


def _success_panel(ax: Axes, x: list[int], overall: list[dict[str, Any]],
                   paper: dict[str, Any] | None, split: str) -> None:
    """The share of won tasks with its count, so a small split's noise is visible."""
    rate = [g.get("success_rate", 0.0) for g in overall]
    ci = [g.get("success_ci95") or [r, r] for g, r in zip(overall, rate, strict=True)]
    ax.errorbar(x, rate, yerr=_interval(rate, ci), fmt="o-", color=colour(0), capsize=5, lw=2,
                ms=7, label="this run (Wilson 95% CI)")
    for xi, r, g in zip(x, rate, overall, strict=True):
        ax.annotate(f"{r:.2f}\n({g.get('successes', '?')}/{g.get('tasks', '?')})", (xi, r),
                    textcoords="offset points", xytext=(12, -4), fontsize=8.5, va="center")
    published = _paper_value(paper, "success")
    if published is not None:
        ax.axhline(published, ls="--", color="#667085", lw=1,
                   label=f"paper MCTS-EP ({published:.2f}, {split.split()[0]})")
    ax.set_ylim(-0.02, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title("Success rate (one attempt per task)")


def _steps_panel(ax: Axes, x: list[int], overall: list[dict[str, Any]],
                 paper: dict[str, Any] | None) -> None:
    """Steps over all tasks and over successes: the paper does not say which it reports."""
    steps_all = [g.get("steps_all") for g in overall]
    steps_won = [g.get("steps_successes") for g in overall]
    ax.plot(x, [_nan(v) for v in steps_all], "o-", color=colour(1), lw=2, label="all tasks")
    ax.plot(x, [_nan(v) for v in steps_won], "s--", color=colour(2), lw=2, label="successes")
    published = _paper_value(paper, "steps")
    if published is not None:
        ax.axhline(published, ls="--", color="#667085", lw=1,
                   label=f"paper MCTS-EP ({published:.1f})")
    ax.set_ylim(bottom=0)
    ax.set_ylabel("average steps")
    ax.set_title("Average steps per episode")


def yield_plot(run: Run, out: Path) -> Plot:
    """|B| (successful trajectories) and |P| (preference pairs) per iteration."""
    title = "|B| and |P| per iteration"
    its = [it for it in run.iterations if it.b is not None or it.p is not None]
    if not its:
        return Plot("yield", title, None, "No search output yet (iter_<i>/search/summary.json): "
                    "|B| / |P| plot skipped.")
    fig, (ax,) = _figure(1, 3.6)
    x = list(range(len(its)))
    width = 0.38
    for shift, key, name, c in ((-width / 2, "b", "|B| trajectories", 2),
                                (width / 2, "p", "|P| pairs", 1)):
        values = [getattr(it, key) or 0 for it in its]
        bars = ax.bar([xi + shift for xi in x], values, width, label=name, color=colour(c))
        ax.bar_label(bars, fontsize=9, padding=2)
    ax.set_xticks(x, [it.name for it in its])
    ax.set_ylabel("count")
    ax.set_title("Data collected by the search (B: successes, P: preference pairs)")
    ax.legend(fontsize=9)
    ax.margins(y=0.15)
    sources = sorted({it.b_source for it in its})
    return _done(fig, out, "yield", title, "Counted from " + "; ".join(sources) + ".")


def sft_plot(run: Run, out: Path) -> Plot:
    title = "SFT training loss"
    curves = [(it, *log_series(it.sft_log, "loss")) for it in run.iterations]
    curves = [(it, s, v) for it, s, v in curves if v]
    if not curves:
        return Plot("sft", title, None, "No SFT log with a loss yet (iter_<i>/sft_log.json): "
                    "SFT loss plot skipped.")
    fig, (ax,) = _figure(1, 3.6)
    for it, steps, values in curves:
        name = f"{it.name} (expert SFT)" if it.index == 0 else f"{it.name} (SFT on B)"
        ax.plot(steps, values, "-", marker="." if len(steps) < 60 else None,
                color=colour(it.index), lw=1.8, label=name)
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.set_title("SFT loss (TRL log_history)")
    ax.legend(fontsize=9)
    return _done(fig, out, "sft", title, "")


def dpo_plot(run: Run, out: Path) -> Plot:
    title = "DPO loss, reward margins and accuracies"
    # (label, colour, line style, log): the "w/o B" ablation's DPO dashed, in iteration 1's colour
    logs = [(it.name, colour(it.index), "-", it.dpo_log) for it in run.iterations if it.dpo_log]
    if run.without_b is not None and run.without_b.dpo_log:
        logs.append(("w/o B", colour(1), "--", run.without_b.dpo_log))
    if not logs:
        return Plot("dpo", title, None, "No DPO log yet (iter_<i>/dpo_log.json): DPO plot "
                    "skipped.")
    fig, axes = _figure(3, 3.6)
    panels = (("loss", "DPO loss"), ("rewards/margins", "reward margin (chosen - rejected)"),
              ("rewards/accuracies", "reward accuracy"))
    for ax, (key, name) in zip(axes, panels, strict=True):
        drawn = False
        for label, hue, style, log in logs:
            steps, values = log_series(log, key)
            if values:
                ax.plot(steps, values, style, marker="." if len(steps) < 60 else None,
                        color=hue, lw=1.8, label=label)
                drawn = True
        if not drawn:
            _empty(ax, f"no '{key}' in the logs")
        else:
            ax.set_xlabel("step")
            ax.legend(fontsize=8.5)
            if key == "rewards/accuracies":
                ax.set_ylim(-0.02, 1.05)
        ax.set_title(name, fontsize=11)
    return _done(fig, out, "dpo", title, "From TRL's DPOTrainer log_history (training steps).")


COST_METRICS: tuple[tuple[str, str], ...] = (
    ("seconds", "seconds per task"), ("env_steps", "env steps per task"),
    ("policy_calls", "policy calls per task"))


def cost_plot(run: Run, out: Path) -> Plot:
    """Box plot per iteration of the per-task search cost, with the tasks as dots."""
    title = "Search cost per task"
    its = [it for it in run.iterations if it.summary]
    if not its:
        return Plot("cost", title, None, "No search summary yet (iter_<i>/search/summary.json): "
                    "search cost plot skipped.")
    fig, axes = _figure(3, 3.6)
    for ax, (key, name) in zip(axes, COST_METRICS, strict=True):
        data = [_values(it, key) for it in its]
        x = list(range(1, len(its) + 1))
        ax.boxplot(data, positions=x, widths=0.5, showfliers=False,
                   medianprops={"color": "#1d2330"})
        for xi, values, it in zip(x, data, its, strict=True):
            jitter = [xi + 0.18 * math.sin(7.3 * k) for k in range(len(values))]
            ax.scatter(jitter, values, s=12, alpha=0.6, color=colour(it.index), zorder=3)
        ax.set_xticks(x, [it.name for it in its])
        ax.set_title(name, fontsize=11)
        ax.set_ylim(bottom=0)
    return _done(fig, out, "cost", title,
                 "One dot per task (search/summary.json); boxes: quartiles and median.")


PLOTS: tuple[Callable[[Run, Path], Plot], ...] = (eval_plot, yield_plot, sft_plot, dpo_plot,
                                                  cost_plot)


def draw_all(run: Run, out: Path) -> dict[str, Plot]:
    """Every figure of the report under ``out`` (``<run>/plots``), keyed by name."""
    plots = [draw(run, out) for draw in PLOTS]
    return {p.key: p for p in plots}


# --- helpers -------------------------------------------------------------------------------


def _done(fig: Figure, out: Path, key: str, title: str, caption: str) -> Plot:
    path = out / f"{key}.png"
    save_png(fig, path)
    return Plot(key, title, path, caption)


def _nan(value: Any) -> float:
    return float(value) if isinstance(value, int | float) else math.nan


def _values(it: Iteration, key: str) -> list[float]:
    return [float(t[key]) for t in it.summary or [] if isinstance(t.get(key), int | float)]
