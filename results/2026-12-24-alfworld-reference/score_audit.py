"""Each pair rule's agreement with ALFWorld's planner on this run's 150 trees, from one audit of
the union of the rules' pairs (finished, or as far as its partial verdicts go):

    python results/2026-12-24-alfworld-reference/score_audit.py

audit/dpo_<rule>.jsonl.gz are the pairs each `search.pair_rule` mines from
run/iter_1/search/trees (results/2026-12-17-pair-rule/mine_pairs.py; `paper` is the run's own
P), audit/union.jsonl.gz every distinct pair of them once. The audit,

    mctsep audit results/2026-12-24-alfworld-reference/audit/union.jsonl.gz \
        --out results/2026-12-24-alfworld-reference/audit/audit_union.json

resumes from audit_union.json.partial.jsonl. A pair's verdict depends only on its decision point
and two actions, so each rule's pairs are scored from the union's verdicts.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from mctsep.analysis.label_audit import from_json
from mctsep.core.files import read_jsonl

AUDIT = Path(__file__).resolve().parent / "audit"
RULES = ("paper", "comparable", "won")


def key(task: str, actions: list[str], a: str, b: str) -> tuple:
    return task, tuple(actions), frozenset((a, b))


def main() -> None:
    final = AUDIT / "audit_union.json"
    verdicts = (json.loads(final.read_text())["rows"] if final.is_file()
                else read_jsonl(AUDIT / "audit_union.json.partial.jsonl"))
    union = read_jsonl(AUDIT / "union.jsonl.gz")
    plans = {}
    for row, verdict in zip(union, verdicts, strict=False):  # a partial audit is a prefix
        audit = from_json(verdict)
        plans[key(row["task"], row["actions"], audit.chosen, audit.rejected)] = {
            audit.chosen: audit.plan_chosen, audit.rejected: audit.plan_rejected,
            "undecided": audit.undecided}
    print(f"{len(verdicts)} of {len(union)} distinct pairs audited"
          + ("" if final.is_file() else " (partial)"))
    print("| rule | pairs | audited | agree | disagree | tie | undecided | agreement | tie share |")
    print("|---|---|---|---|---|---|---|---|---|")
    for rule in RULES:
        rows = read_jsonl(AUDIT / f"dpo_{rule}.jsonl.gz")
        n: Counter[str] = Counter()
        for row in rows:
            chosen, rejected = row["chosen"][-1]["content"], row["rejected"][-1]["content"]
            plan = plans.get(key(row["task"], row["actions"], chosen, rejected))
            if plan is not None:
                n[from_json(verdict_fields(plan, chosen, rejected)).verdict] += 1
        audited, decided = sum(n.values()), n["agree"] + n["disagree"]
        rate = f"{n['agree'] / decided:.2f}" if decided else "-"
        # the tie share among pairs the planner answered (undecided ones are neither)
        answered = decided + n["tie"]
        ties = f"{n['tie'] / answered:.2f}" if answered else "-"
        print(f"| {rule} | {len(rows)} | {audited} | {n['agree']} | {n['disagree']} | "
              f"{n['tie']} | {n['undecided']} | {rate} | {ties} |")


def verdict_fields(plan: dict, chosen: str, rejected: str) -> dict:
    """A PairAudit's fields for this rule's order of the pair (only the plans decide)."""
    return {"task": "", "depth": 0, "chosen": chosen, "rejected": rejected, "q_chosen": 0.0,
            "q_rejected": 0.0, "n_rejected": 0, "plan_chosen": plan[chosen],
            "plan_rejected": plan[rejected], "undecided": plan["undecided"]}


if __name__ == "__main__":
    main()
