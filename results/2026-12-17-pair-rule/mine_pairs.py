"""P mined twice from one search's trees: the paper's Q rule and the comparable-estimate rule.

    python results/2026-12-17-pair-rule/mine_pairs.py RUN/iter_1/search OUT_DIR

The search itself does not depend on the pair rule, so both P come from the very same trees:
the comparison isolates the rule. Writes OUT_DIR/dpo_paper.jsonl and dpo_comparable.jsonl (the
rows `mctsep audit` reads) and prints how many pairs each rule keeps and from how many tasks.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mctsep.config import SearchConfig
from mctsep.pipeline import load_config
from mctsep.search.extract import preference_pairs
from mctsep.search.tree import Tree
from mctsep.train.datasets import dpo_rows, write_jsonl


def main() -> None:
    search, out = Path(sys.argv[1]), Path(sys.argv[2])
    cfg = load_config(search.parents[1])
    s: SearchConfig = cfg.search
    trees = [Tree.load(p) for p in sorted((search / "trees").glob("*.json"))]
    out.mkdir(parents=True, exist_ok=True)
    for rule in ("paper", "comparable"):
        pairs = [p for t in trees for p in preference_pairs(t, s.pair_margin, s.pair_min_visits,
                                                             rule)]
        n = write_jsonl(out / f"dpo_{rule}.jsonl", dpo_rows(pairs, cfg.policy))
        tasks = len({p.task.id for p in pairs})
        print(f"{rule}: {n} pairs from {tasks} of {len(trees)} trees")


if __name__ == "__main__":
    main()
