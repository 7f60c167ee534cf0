"""How many pairs each pair rule and margin keeps from one search's trees, and of which kinds.

    python results/2026-12-24-webshop-pair-margin/pair_counts.py RUN/iter_1/search/trees

The Buy Now / option columns are the pairs that taught the skip_idle run's DPO to buy early
(../2026-12-23-webshop-skip-idle/README.md, "DPO on P").
"""

from __future__ import annotations

import collections
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "2026-12-19-webshop-cpu"))

from pair_kinds import kind  # noqa: E402

from mctsep.search.extract import preference_pairs  # noqa: E402
from mctsep.search.tree import Tree  # noqa: E402

CASES = (("paper", 0.0), ("paper", 0.05), ("paper", 0.1), ("comparable", 0.0),
         ("comparable", 0.05), ("won", 0.0))


def main(folder: Path) -> None:
    trees = [Tree.load(p) for p in sorted(folder.glob("*.json"))]
    print("| rule | margin | pairs | trees | Buy Now over option | option over Buy Now |"
          " open a result over next / prev |\n|---|---|---|---|---|---|---|")
    for rule, margin in CASES:
        pairs = [p for t in trees for p in preference_pairs(t, margin, 1, rule)]
        kinds = collections.Counter((kind(p.chosen), kind(p.rejected)) for p in pairs)
        print(f"| {rule} | {margin} | {len(pairs)} | {len({p.task.id for p in pairs})} | "
              f"{kinds['buy now', 'option']} | {kinds['option', 'buy now']} | "
              f"{kinds['open a result', 'next / prev page']} |")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
