"""Each pair rule's agreement with the planner, from one audit of the union of both P.

    python results/2026-12-17-pair-rule/score_rules.py OUT_DIR

Reads every OUT_DIR/union_<part>.jsonl with the verdicts `mctsep audit --out` wrote for it
(audit_<part>.json: one verdict per row, in row order; the parts together must cover the union
of both P), then labels every pair of
dpo_paper.jsonl and dpo_comparable.jsonl by its decision point and actions: the planner's plan
lengths after each action are the same whichever rule chose, so a pair the other rule orders
the other way gets the opposite verdict. Prints one table and writes OUT_DIR/rules.json.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from mine_pairs import RULES, pair_key

from mctsep.analysis.label_audit import PairAudit
from mctsep.train.datasets import read_jsonl


def verdict(plan_chosen: int | None, plan_rejected: int | None) -> str:
    """``label_audit.PairAudit.verdict`` of these two plan lengths."""
    return PairAudit("", 0, "", "", 0.0, 0.0, 0, plan_chosen, plan_rejected).verdict


def read_plans(out: Path) -> dict[tuple, dict[str, int | None]]:
    """The planner's plan length after each action of every audited pair."""
    plans: dict[tuple, dict[str, int | None]] = {}
    parts = sorted(p.stem.removeprefix("union_") for p in out.glob("union_*.jsonl"))
    for part in parts:
        rows = read_jsonl(out / f"union_{part}.jsonl")
        audited = json.loads((out / f"audit_{part}.json").read_text())["rows"]
        assert len(rows) == len(audited), f"audit_{part}.json does not match union_{part}.jsonl"
        for row, a in zip(rows, audited, strict=True):
            plans[pair_key(row)] = {a["chosen"]: a["plan_chosen"],
                                    a["rejected"]: a["plan_rejected"]}
    return plans


def main() -> None:
    out = Path(sys.argv[1])
    plans = read_plans(out)
    result = {}
    for rule in RULES:
        counts = {"agree": 0, "disagree": 0, "tie": 0}
        for row in read_jsonl(out / f"dpo_{rule}.jsonl"):
            plan = plans[pair_key(row)]
            chosen, rejected = row["chosen"][-1]["content"], row["rejected"][-1]["content"]
            counts[verdict(plan[chosen], plan[rejected])] += 1
        pairs = sum(counts.values())
        decided = counts["agree"] + counts["disagree"]
        result[rule] = {"pairs": pairs, **counts,
                        "agreement": counts["agree"] / decided if decided else None,
                        "tie_share": counts["tie"] / pairs if pairs else None}
    print("| rule | pairs | agree | disagree | tie | agreement (agree / decided) | tie share |")
    print("|---|---|---|---|---|---|---|")
    for rule, r in result.items():
        agreement = "-" if r["agreement"] is None else f"{r['agreement']:.2f}"
        ties = "-" if r["tie_share"] is None else f"{r['tie_share']:.2f}"
        print(f"| {rule} | {r['pairs']} | {r['agree']} | {r['disagree']} | {r['tie']} | "
              f"{agreement} | {ties} |")
    (out / "rules.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
