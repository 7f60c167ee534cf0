"""Two evaluations compared task by task (``evaluate.paired``): the means, the paired
difference and its bootstrap interval, the counts up and down, from run folders and archives."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from mctsep.evaluate.paired import CompareError, Difference, compare, interval, outcomes


def evaluation(folder: Path, results: dict[str, tuple[float, bool]], metric: str | None = None,
               gz: bool = False) -> Path:
    """An evaluation folder as `mctsep eval` writes it (an archive's, gzipped, with ``gz``)."""
    (folder / "episodes").mkdir(parents=True)
    for task, (reward, won) in results.items():
        text = json.dumps({"task": task, "task_type": "t", "won": won, "steps": 3,
                           "progress": reward, "actions": [], "observations": []})
        name = task.replace("/", "_")
        if gz:
            (folder / "episodes" / f"{name}.json.gz").write_bytes(gzip.compress(text.encode()))
        else:
            (folder / "episodes" / f"{name}.json").write_text(text)
    if metric is not None:
        (folder / "eval.json").write_text(json.dumps({"meta": {"metric": metric}}))
    return folder


def test_a_reward_evaluation_is_compared_on_reward_then_success_over_common_tasks(
    tmp_path: Path
) -> None:
    before = evaluation(tmp_path / "a", {"g/1": (0.0, False), "g/2": (0.5, False),
                                         "g/3": (1.0, True), "g/4": (1.0, True)}, "reward")
    after = evaluation(tmp_path / "b", {"g/1": (1.0, True), "g/2": (0.5, False),
                                        "g/3": (1.0, True), "g/4": (0.25, False),
                                        "g/5": (1.0, True)}, "reward", gz=True)
    result = compare(before, after)
    assert (result.tasks, result.only_before, result.only_after) == (4, 0, 1)
    assert (result.up, result.down, result.same) == (1, 1, 2)
    reward, success = result.differences
    assert reward.measure == "reward x 100" and success.measure == "success"
    assert (reward.before, reward.after) == (62.5, 68.75)
    assert reward.diff == pytest.approx(6.25)
    assert reward.low <= reward.diff <= reward.high and not reward.resolved
    assert (success.before, success.after, success.diff) == (0.5, 0.5, 0.0)  # 1 won, 1 lost
    assert compare(before, after) == result  # seeded: the same interval again


def test_a_success_evaluation_has_one_measure_and_a_shift_on_every_task_is_resolved(
    tmp_path: Path
) -> None:
    tasks = [f"t{i}" for i in range(30)]
    before = evaluation(tmp_path / "a", {t: (0.0, False) for t in tasks})
    after = evaluation(tmp_path / "b", {t: (1.0, t != "t0") for t in tasks})
    result = compare(before, after)
    (success,) = result.differences
    assert success.measure == "success" and success.resolved and success.low > 0.8
    assert (result.up, result.down) == (29, 0)  # counted on success, the headline here
    worse = compare(after, before)
    assert worse.differences[0].high < 0 and worse.differences[0].resolved


def test_the_interval_is_the_bootstraps_percentiles() -> None:
    diffs = np.array([0.0, 1.0] * 50)
    low, high = interval(diffs, 4000, 0)
    assert 0.38 < low < 0.45 and 0.55 < high < 0.62  # 0.5 +- 1.96 * 0.05
    assert interval(np.ones(10), 500, 1) == (1.0, 1.0)


def test_folders_that_cannot_be_compared_say_why(tmp_path: Path) -> None:
    a = evaluation(tmp_path / "a", {"x": (1.0, True)})
    b = evaluation(tmp_path / "b", {"y": (1.0, True)})
    with pytest.raises(CompareError, match="no task in common"):
        compare(a, b)
    with pytest.raises(CompareError, match="holds no episodes/"):
        compare(a, tmp_path / "nothing")
    with pytest.raises(CompareError, match="at least 100"):
        compare(a, a, resamples=10)
    (a / "episodes" / "x.json").write_text(json.dumps({"task": "x", "won": True}))
    with pytest.raises(CompareError, match="x.json is not an episode.*progress"):
        outcomes(a)


def test_a_difference_prints_reward_to_one_decimal_and_success_to_two() -> None:
    reward = Difference("reward x 100", 47.8, 62.9, 15.15, 9.72, 20.68)
    success = Difference("success", 0.26, 0.17, -0.09, -0.151, -0.029)
    assert (reward.spec, reward.span) == (".1f", "+9.7 to +20.7")
    assert (success.spec, success.span) == (".2f", "-0.15 to -0.03")
