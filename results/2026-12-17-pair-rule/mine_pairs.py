"""P mined from one search's trees under each pair rule: paper (Q), comparable, won.

    python results/2026-12-17-pair-rule/mine_pairs.py RUN/iter_1/search OUT_DIR

The search itself does not depend on the pair rule, so both P come from the very same trees:
the comparison isolates the rule. Writes OUT_DIR/dpo_paper.jsonl and dpo_comparable.jsonl (the
rows `mctsep audit` reads) and prints how many pairs each rule keeps and from how many tasks.
The two share most decision points, so it also writes union.jsonl: every distinct pair of
either (a decision point and two actions, in either order) once, split into union_a.jsonl and
union_b.jsonl for two audits at once; `score_rules.py` reads their verdicts back per rule.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mctsep.config import SearchConfig
from mctsep.pipeline import load_config
from mctsep.search.extract import preference_pairs
from mctsep.search.tree import Tree
from mctsep.train.datasets import dpo_rows, write_jsonl

RULES = ("paper", "comparable", "won")


def main() -> None:
    search, out = Path(sys.argv[1]), Path(sys.argv[2])
    cfg = load_config(search.parents[1])
    s: SearchConfig = cfg.search
    trees = [Tree.load(p) for p in sorted((search / "trees").glob("*.json"))]
    out.mkdir(parents=True, exist_ok=True)
    union: dict[tuple, dict] = {}
    for rule in RULES:
        pairs = [p for t in trees for p in preference_pairs(t, s.pair_margin, s.pair_min_visits,
                                                             rule)]
        rows = dpo_rows(pairs, cfg.policy)
        n = write_jsonl(out / f"dpo_{rule}.jsonl", rows)
        tasks = len({p.task.id for p in pairs})
        print(f"{rule}: {n} pairs from {tasks} of {len(trees)} trees")
        for row in rows:
            union.setdefault(pair_key(row), row)
    rows = list(union.values())
    write_jsonl(out / "union.jsonl", rows)
    half = (len(rows) + 1) // 2
    write_jsonl(out / "union_a.jsonl", rows[:half])
    write_jsonl(out / "union_b.jsonl", rows[half:])
    print(f"union: {len(rows)} distinct pairs")


def pair_key(row: dict) -> tuple:
    """A decision point and its two actions, whichever is chosen."""
    chosen, rejected = row["chosen"][-1]["content"], row["rejected"][-1]["content"]
    return (row["task"], tuple(row["actions"]), frozenset((chosen, rejected)))


if __name__ == "__main__":
    main()
