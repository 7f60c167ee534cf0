"""Where each rule's pairs agree with the planner: the breakdowns in this folder's README.

    gunzip -k audit/*.gz && python results/2026-12-17-pair-rule/breakdown.py audit

Reads the same files as ``score_rules.py`` and prints, for subsets of the paper-rule and
comparable-rule P, the planner's verdicts and the agreement on decided pairs.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from mine_pairs import pair_key
from score_rules import read_plans, verdict

from mctsep.train.datasets import read_jsonl

Row = dict


def main() -> None:
    out = Path(sys.argv[1])
    plans = read_plans(out)
    paper = read_jsonl(out / "dpo_paper.jsonl")
    comparable = read_jsonl(out / "dpo_comparable.jsonl")
    kept = {pair_key(r) for r in comparable}

    def show(name: str, rows: list[Row]) -> None:
        n = {"agree": 0, "disagree": 0, "tie": 0}
        for r in rows:
            plan = plans[pair_key(r)]
            n[verdict(plan[r["chosen"][-1]["content"]], plan[r["rejected"][-1]["content"]])] += 1
        decided = n["agree"] + n["disagree"]
        rate = f"{n['agree'] / decided:.2f}" if decided else "-"
        print(f"| {name} | {len(rows)} | {n['agree']} | {n['disagree']} | {n['tie']} | {rate} |")

    subsets: list[tuple[str, list[Row], Callable[[Row], bool]]] = [
        ("paper: kept by comparable", paper, lambda r: pair_key(r) in kept),
        ("paper: dropped by comparable", paper, lambda r: pair_key(r) not in kept),
        ("paper: rejected Q = 0", paper, lambda r: r["q_rejected"] == 0),
        ("paper: rejected Q > 0", paper, lambda r: r["q_rejected"] > 0),
        ("paper: Q gap > 0.1", paper, lambda r: r["q_chosen"] - r["q_rejected"] > 0.1),
        ("paper: Q gap > 0.2", paper, lambda r: r["q_chosen"] - r["q_rejected"] > 0.2),
        ("comparable: chosen's outcome won (1)", comparable,
         lambda r: r["outcome_chosen"] == 1.0),
        ("comparable: chosen's outcome partial (0.5)", comparable,
         lambda r: r["outcome_chosen"] == 0.5),
    ]
    print("| subset | pairs | agree | disagree | tie | agreement |")
    print("|---|---|---|---|---|---|")
    for name, rows, keep in subsets:
        show(name, [r for r in rows if keep(r)])


if __name__ == "__main__":
    main()
