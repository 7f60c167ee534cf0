"""Two evaluations of the same tasks compared task by task: the difference and its interval.

Why paired: every stage of a run plays the same tasks once each, so much of the spread between
two stages' scores is which tasks are hard, shared by both. Two independent 95% intervals set
side by side (the stage table's) ignore that and overlap for differences a paired interval
resolves; the question a run asks ("did the iteration beat imitation?") is about the
difference, so it is measured on the difference: the mean of per-task differences with a
percentile bootstrap interval over tasks.

The bootstrap is a few lines of numpy (scipy is not a dependency, and its ``stats.bootstrap``
would add nothing for a mean). Seeded: the same folders print the same interval.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mctsep.core.errors import UserError
from mctsep.core.files import read_json


class CompareError(UserError):
    """Folders that are not evaluations, or evaluations with no task in common."""


@dataclass(frozen=True)
class Outcome:
    reward: float  # the episode's final progress (WebShop: its reward; ALFWorld: goal progress)
    won: bool


@dataclass(frozen=True)
class Difference:
    measure: str  # "reward x 100" or "success"
    before: float
    after: float
    diff: float  # after - before, mean over the common tasks
    low: float  # 95% percentile bootstrap interval of ``diff``
    high: float

    @property
    def resolved(self) -> bool:
        """The interval excludes zero: the difference is more than the noise over tasks."""
        return self.low > 0 or self.high < 0

    @property
    def spec(self) -> str:
        """How its numbers print: reward x 100 to one decimal, a success rate to two."""
        return ".1f" if self.measure.startswith("reward") else ".2f"

    @property
    def span(self) -> str:
        """The interval as tables print it: "+9.7 to +20.7"."""
        return f"{self.low:+{self.spec}} to {self.high:+{self.spec}}"


@dataclass(frozen=True)
class Comparison:
    tasks: int  # played by both
    only_before: int  # played by one of the two only (a stage still running, another limit)
    only_after: int
    differences: list[Difference]
    up: int  # tasks whose headline measure rose
    down: int

    @property
    def same(self) -> int:
        return self.tasks - self.up - self.down


def outcomes(folder: Path) -> dict[str, Outcome]:
    """Task id -> outcome of every episode under ``folder/episodes`` (a run folder's ``.json``
    files or an archive's ``.json.gz``)."""
    folder = Path(folder)
    files = sorted((folder / "episodes").glob("*.json*")) if folder.is_dir() else []
    if not files:
        raise CompareError(f"{folder} holds no episodes/: pass an evaluation folder (a run's "
                           "eval_base, iter_<i>/eval, iter_<i>/eval_sft, or an eval --out)")
    found = {}
    for path in files:
        episode = read_json(path, dict, "pass the evaluation folder mctsep wrote")
        try:
            found[str(episode["task"])] = Outcome(float(episode["progress"]), bool(episode["won"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise CompareError(f"{path} is not an episode mctsep wrote (no {exc}): pass the "
                               "evaluation folder mctsep wrote") from exc
    return found


def metric(folder: Path) -> str:
    """The evaluation's headline ("reward" on WebShop, else "success"), from its eval.json."""
    for name in ("eval.json", "eval.json.gz"):
        path = Path(folder) / name
        if path.is_file():
            meta = read_json(path, dict).get("meta") or {}
            return str(meta.get("metric") or "success")
    return "success"


def interval(diffs: np.ndarray, resamples: int, seed: int) -> tuple[float, float]:
    """The 95% percentile bootstrap interval of the mean of ``diffs``."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(diffs), size=(resamples, len(diffs)))
    means = diffs[picks].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def compare(before: Path, after: Path, resamples: int = 10_000, seed: int = 0) -> Comparison:
    """``after`` against ``before`` over the tasks both played."""
    if resamples < 100:
        raise CompareError(f"resamples={resamples}: a 95% interval needs at least 100")
    a, b = outcomes(before), outcomes(after)
    common = sorted(set(a) & set(b))
    if not common:
        raise CompareError(f"{before} and {after} played no task in common: compare two "
                           "evaluations of the same split")
    reward = "reward" in (metric(before), metric(after))
    measures = [("reward x 100", 100.0, lambda o: o.reward)] if reward else []
    measures.append(("success", 1.0, lambda o: float(o.won)))
    differences = []
    for name, scale, value in measures:
        x = np.array([scale * value(a[t]) for t in common])
        y = np.array([scale * value(b[t]) for t in common])
        low, high = interval(y - x, resamples, seed)
        differences.append(Difference(name, float(x.mean()), float(y.mean()),
                                      float((y - x).mean()), low, high))
    head = measures[0][2]
    up = sum(head(b[t]) > head(a[t]) for t in common)
    down = sum(head(b[t]) < head(a[t]) for t in common)
    return Comparison(len(common), len(set(a) - set(b)), len(set(b) - set(a)), differences,
                      up, down)
