"""Two evaluations of the same test goals compared goal by goal: the difference and its interval.

Both stages play the same first 200 test goals, one attempt each, so the difference in reward is
measured with less noise goal by goal than by setting two independent intervals side by side.
This prints, over the goals both evaluations played (a stage still running counts what it has),
the mean reward x 100 of each, their difference with a 95% bootstrap interval over goals
(10,000 resamples, seed 0), the same for success, and how many goals went up, down or stayed.
Usage (the archive's episodes are gzipped, a run folder's are not):

    python paired_diff.py run/iter_0/eval run/iter_1/eval_sft
"""

from __future__ import annotations

import gzip
import json
import random
import sys
from pathlib import Path


def outcomes(folder: Path) -> dict[str, tuple[float, bool]]:
    """Task id -> (reward, success) for every episode written under ``folder/episodes``."""
    found = {}
    for path in (folder / "episodes").iterdir():
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt") as fh:
            episode = json.load(fh)
        found[episode["task"]] = (float(episode["progress"]), bool(episode["won"]))
    return found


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
    reward = [100 * (b[t][0] - a[t][0]) for t in common]
    success = [float(b[t][1]) - float(a[t][1]) for t in common]
    lo, hi = interval(reward)
    slo, shi = interval(success)
    up = sum(d > 0 for d in reward)
    down = sum(d < 0 for d in reward)
    n = len(common)
    print(f"{n} goals played by both\n")
    print("| measure | before | after | after - before | 95% interval |\n|---|---|---|---|---|")
    rows = {
        "reward x 100": (
            100 * mean([a[t][0] for t in common]),
            100 * mean([b[t][0] for t in common]),
            mean(reward),
            lo,
            hi,
            ".1f",
        ),
        "success": (
            mean([a[t][1] for t in common]),
            mean([b[t][1] for t in common]),
            mean(success),
            slo,
            shi,
            ".2f",
        ),
    }
    for name, (x, y, d, low, high, f) in rows.items():
        print(f"| {name} | {x:{f}} | {y:{f}} | {d:+{f}} | {low:+{f}} to {high:+{f}} |")
    print(f"\nreward up on {up} goals, down on {down}, the same on {n - up - down}")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
