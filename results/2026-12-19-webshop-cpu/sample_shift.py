"""How far the run's training goals are from its test goals: category and number of goal options.

The run drew its 200 expert goals and its 200 search goals stratified over the five categories
(`loop.task_sample: stratified`, the default then); the first 200 test goals are WebShop's
shuffle, 81% fashion. This prints, for each set, its category shares and how many options its
goals ask for, beside the uniform draw (`loop.task_sample: uniform`) of the same size and seed;
and for B, the searched goals that were won. Usage (needs $WEBSHOP_DATA):

    python sample_shift.py run/iter_1/search/summary.json.gz
"""

from __future__ import annotations

import collections
import gzip
import json
import sys
from pathlib import Path

from mctsep.core.sampling import draw
from mctsep.envs.webshop.goals import TASK_TYPES, WebShopTasks, parse_task_id

LOOP_SEED = 0  # configs/webshop_cpu.yaml keeps loop.seed's default


def row(name: str, goals: list[dict]) -> str:
    n = len(goals)
    shares = collections.Counter(g["category"] for g in goals)
    options = collections.Counter(min(len(g["goal_options"]), 3) for g in goals)
    cells = [f"{shares[t] / n:.2f}" for t in TASK_TYPES]
    cells += [f"{options[k] / n:.2f}" for k in range(4)]
    return f"| {name} | {n} | " + " | ".join(cells) + " |"


def main(summary: Path) -> None:
    source = WebShopTasks()
    goals = source.goals

    def of(tasks: list) -> list[dict]:
        return [goals[parse_task_id(t.id)[1]] for t in tasks]

    train, test = source.tasks("train"), source.tasks("test")
    with gzip.open(summary, "rt") as fh:
        won = [r["task"] for r in json.load(fh) if r["won"]]
    header = " | ".join(TASK_TYPES) + " | 0 options | 1 | 2 | 3+"
    print(f"| goals | n | {header} |\n|" + "---|" * (2 + len(TASK_TYPES) + 4))
    print(row("test, first 200 (evaluated)", of(test[:200])))
    for stage, salt in (("expert", "expert"), ("search", "s1")):
        for how in ("stratified", "uniform"):
            drawn = draw(train, 200, f"{LOOP_SEED}:{salt}", how)
            mark = " (this run)" if how == "stratified" else ""
            print(row(f"{stage}, {how}{mark}", of(drawn)))
    print(row("searched and won (B's goals)", [goals[parse_task_id(t)[1]] for t in won]))
    run_expert = Path(summary).parents[2] / "iter_0" / "expert_sft.jsonl.gz"
    if run_expert.exists():  # the draw above is the one the run made
        with gzip.open(run_expert, "rt") as fh:
            ids = {json.loads(line)["task"] for line in fh}
        same = ids == {t.id for t in draw(train, 200, f"{LOOP_SEED}:expert", "stratified")}
        print(f"\nthe run's expert goals are the stratified draw above: {same}")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
