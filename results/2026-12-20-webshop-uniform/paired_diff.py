"""Two evaluations of the same test goals compared goal by goal: the difference and its interval.

Both stages play the same first 200 test goals, one attempt each, so the difference in reward is
measured with less noise goal by goal than by setting two independent intervals side by side.
This prints, over the goals both evaluations played (a stage still running counts what it has),
the mean reward x 100 of each, their difference with a 95% bootstrap interval over goals
(10,000 resamples, seed 0), the same for success, and how many goals went up, down or stayed.
Usage (the archive's episodes are gzipped, a run folder's are not; it reads them with
the first run's `option_clicks.py`, so that folder must lie beside this one):

    python paired_diff.py run/iter_0/eval run/iter_1/eval_sft
"""

from __future__ import annotations

import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "2026-12-19-webshop-cpu"))

from option_clicks import episodes  # noqa: E402


def outcomes(folder: Path) -> dict[str, tuple[float, bool]]:
    """Task id -> (reward, success) for every episode written under ``folder/episodes``."""
    return {e["task"]: (float(e["progress"]), bool(e["won"])) for e in episodes(folder)}


def mean(values: list[float]) -> float:
    return sum(values) / len(values)


def interval(diffs: list[float], resamples: int = 10_000) -> tuple[float, float]:
    """A 95% percentile bootstrap interval of the mean of ``diffs``."""
    rng = random.Random(0)
    means = sorted(sum(rng.choices(diffs, k=len(diffs))) / len(diffs) for _ in range(resamples))
    return means[int(0.025 * resamples)], means[int(0.975 * resamples) - 1]


def main(before: Path, after: Path) -> None:
    a, b = outcomes(before), outcomes(after)
    common = sorted(set(a) & set(b))
    if not common:
        raise SystemExit(f"no goal was played by both {before} and {after}")
    n = len(common)
    print(f"{n} goals played by both\n")
    print("| measure | before | after | after - before | 95% interval |\n|---|---|---|---|---|")
    # The mean_ci of evaluate/tables.py clips to [0, 1]; a difference lies in [-1, 1], hence this.
    for name, index, scale, f in (("reward x 100", 0, 100.0, ".1f"), ("success", 1, 1.0, ".2f")):
        diffs = [scale * (float(b[t][index]) - float(a[t][index])) for t in common]
        x = scale * mean([float(a[t][index]) for t in common])
        y = scale * mean([float(b[t][index]) for t in common])
        low, high = interval(diffs)
        print(f"| {name} | {x:{f}} | {y:{f}} | {mean(diffs):+{f}} | {low:+{f}} to {high:+{f}} |")
    up = sum(b[t][0] > a[t][0] for t in common)
    down = sum(b[t][0] < a[t][0] for t in common)
    print(f"\nreward up on {up} goals, down on {down}, the same on {n - up - down}")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
