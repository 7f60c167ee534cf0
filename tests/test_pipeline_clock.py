"""A stage's wall time reaches timings.json while it runs (``pipeline.StageClock``), so a run
killed outright (SIGKILL at a session's end runs no ``finally``) keeps all but the last tick."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from mctsep import pipeline
from mctsep.core.layout import RunLayout
from mctsep.pipeline import StageClock, add_time


def recorded(layout: RunLayout) -> dict[str, float]:
    return json.loads(layout.timings.read_text()) if layout.timings.is_file() else {}


def test_a_running_stage_writes_its_time_as_it_goes_and_the_total_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(pipeline, "CLOCK_SECONDS", 0.1)
    layout = RunLayout(tmp_path)
    add_time(layout, "expert SFT", 30.0)  # an earlier attempt's
    seen = []
    start = time.perf_counter()
    with StageClock(layout, "expert SFT"):
        for _ in range(6):
            time.sleep(0.15)
            seen.append(recorded(layout)["expert SFT"])
    elapsed = time.perf_counter() - start
    assert seen[-1] > 30.0  # written while the stage ran: what a SIGKILL would leave
    assert seen == sorted(seen)
    total = recorded(layout)["expert SFT"] - 30.0
    assert total == pytest.approx(elapsed, abs=0.3)  # every tick counted once, none twice


def test_a_stage_that_raises_still_adds_its_time(tmp_path: Path) -> None:
    layout = RunLayout(tmp_path)
    with pytest.raises(KeyboardInterrupt), StageClock(layout, "iteration 1: search"):
        time.sleep(0.2)
        raise KeyboardInterrupt
    assert recorded(layout)["iteration 1: search"] == pytest.approx(0.2, abs=0.1)
