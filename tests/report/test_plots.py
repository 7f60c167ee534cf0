"""The stage plot: reward x 100 first where it is the headline; the w/o DPO and w/o B stages in
place."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from matplotlib.axes import Axes

from mctsep.report.data import load_run
from mctsep.report.plots import dpo_plot, eval_figure, eval_plot
from tests.report.runs import full_run, shop_report, shop_run

SFT_TICK = "iter_1\nafter SFT on B\n(w/o DPO)"


def ticks(ax: Axes) -> list[str]:
    return [t.get_text() for t in ax.get_xticklabels()]


def legend(ax: Axes) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_a_reward_run_plots_reward_x_100_with_its_interval_then_success(tmp_path: Path) -> None:
    run = load_run(shop_run(tmp_path / "run"))
    fig = eval_figure(run, run.evaluated())
    reward, success, steps = fig.axes
    assert [a.get_ylabel() for a in fig.axes] == ["mean reward x 100", "success rate",
                                                  "average steps"]
    stages = ("base", "iter_0", "iter_1_sft", "iter_1")
    line = reward.get_lines()[0]
    expected = [100 * shop_report(s)["overall"]["mean_progress"] for s in stages]
    assert list(line.get_ydata()) == expected
    lo, hi = shop_report("iter_1")["overall"]["progress_ci95"]
    bars = reward.collections[0].get_segments()  # the error bars, one segment per stage
    assert [round(v, 6) for v in bars[3][:, 1]] == [round(100 * lo, 6), round(100 * hi, 6)]
    assert list(success.get_lines()[0].get_ydata()) == [0.1, 0.3, 0.4, 0.6]
    # The paper publishes WebShop's reward only: a line on the reward panel, none on success.
    assert "paper MCTS-EP (81.0, test)" in legend(reward)
    assert not any(t.startswith("paper") for t in legend(success))
    for ax in (reward, success, steps):  # three panels: narrower columns, shorter lines
        assert ticks(ax) == ["base", "iter_0\n(expert\nSFT)",
                             "iter_1\nafter SFT\non B\n(w/o DPO)", "iter_1"]


def test_a_reward_run_says_so_in_its_title_and_caption(tmp_path: Path) -> None:
    root = shop_run(tmp_path / "run")
    plot = eval_plot(load_run(root), root / "plots")
    assert plot.path is not None and plot.path.is_file()
    assert plot.title == "Reward, success rate and steps per stage"
    assert "normal 95% interval of the mean reward" in plot.note


def test_an_alfworld_run_keeps_its_two_panels(tmp_path: Path) -> None:
    root = full_run(tmp_path / "run", eval_sft=True)
    run = load_run(root)
    fig = eval_figure(run, run.evaluated())
    assert [a.get_ylabel() for a in fig.axes] == ["success rate", "average steps"]
    assert ticks(fig.axes[0]) == ["base", "iter_0\n(expert SFT)", SFT_TICK, "iter_1"]
    assert [round(v, 2) for v in fig.axes[0].get_lines()[0].get_ydata()] == [0.11, 0.5, 0.67,
                                                                              0.83]
    assert any(t.startswith("paper MCTS-EP (") for t in legend(fig.axes[0]))
    plot = eval_plot(run, root / "plots")
    assert plot.title == "Success rate and steps per stage"
    assert plot.note == "Error bars: Wilson 95% interval of the success rate."


def test_the_w_o_b_stage_is_a_point_before_w_o_dpo_and_its_dpo_a_dashed_curve(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    root = full_run(tmp_path / "run", eval_sft=True, without_b=True)
    run = load_run(root)
    fig = eval_figure(run, run.evaluated())
    # five stages: labels wrapped as a reward run's three panels wrap them
    assert ticks(fig.axes[0]) == ["base", "iter_0\n(expert\nSFT)",
                                  "iter_1\nafter DPO\non P only\n(w/o B)",
                                  "iter_1\nafter SFT\non B\n(w/o DPO)", "iter_1"]
    assert [round(v, 2) for v in fig.axes[0].get_lines()[0].get_ydata()] == [0.11, 0.5, 0.61,
                                                                              0.67, 0.83]
    drawn: list[tuple[str, str]] = []
    original = Axes.plot

    def spy(ax: Axes, *args: Any, **kwargs: Any) -> Any:  # each DPO curve's label and style
        drawn.append((kwargs.get("label"), args[2]))
        return original(ax, *args, **kwargs)

    monkeypatch.setattr(Axes, "plot", spy)
    assert dpo_plot(run, root / "plots").path is not None
    assert ("w/o B", "--") in drawn and ("iter_1", "-") in drawn
