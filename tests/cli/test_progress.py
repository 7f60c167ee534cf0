"""Progress off a terminal: a long run logging to a file prints plain, throttled lines."""

from __future__ import annotations

import io

from rich.console import Console

from mctsep.cli.progress import progress_line, task_progress


def run_bars(terminal: bool, interval: float, settle: float = 0.0, resumed: int = 0) -> str:
    """Three steps of a stage that had already finished ``resumed`` tasks."""
    out = io.StringIO()
    bars = task_progress(Console(file=out, force_terminal=terminal, width=100))
    bars.interval = interval
    bars.settle = settle
    with bars:
        job = bars.add_task("eval base model", total=resumed + 3)
        for _ in range(resumed):  # the recount a resumed stage does first
            bars.advance(job)
        for _ in range(3):
            if settle:
                bars.tasks[0].start_time -= settle  # a step that took real time
            bars.advance(job)
        bars.update(job, description="eval base model (done)")  # after the end: no new line
    return out.getvalue()


def test_off_a_terminal_each_step_prints_a_line_when_the_interval_allows() -> None:
    lines = [line for line in run_bars(False, 0.0).splitlines() if " elapsed" in line]
    assert [line.split(",")[0] for line in lines] == [
        "eval base model: 1/3", "eval base model: 2/3", "eval base model: 3/3"]


def test_off_a_terminal_a_long_interval_leaves_the_first_step_and_the_end() -> None:
    lines = [line for line in run_bars(False, 3600.0).splitlines() if " elapsed" in line]
    assert [line.split(",")[0] for line in lines] == ["eval base model: 1/3",
                                                      "eval base model: 3/3"]


def test_a_resumed_stage_first_says_how_far_it_stands() -> None:
    lines = [line for line in run_bars(False, 0.0, settle=5.0, resumed=5).splitlines()
             if " elapsed" in line]
    assert [line.split(",")[0] for line in lines] == [
        "eval base model: 6/8", "eval base model: 7/8", "eval base model: 8/8"]


def test_on_a_terminal_no_lines_are_added() -> None:
    assert " elapsed" not in run_bars(True, 0.0)


def test_the_line_reads_without_a_total_or_an_estimate() -> None:
    assert progress_line("SFT", 0, None, 5.0, None) == "SFT: 0, 0:05 elapsed"
    assert progress_line("SFT", 3, 50, 3725.0, 61.0) == "SFT: 3/50, 1:02:05 elapsed, ~1:01 left"
