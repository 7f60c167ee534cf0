"""How much of B the policy already plays: per searched task, does the greedy rollout that
follows the root's top-prior action win, and did the search's episode win?

    python results/2026-12-24-alfworld-reference/b_audit.py \
        results/2026-12-24-alfworld-reference/run/iter_1/search

The search's first simulation from the root takes the highest-prior action and plays greedily
to the horizon (search.max_depth steps), which is what the policy entering the search would do
alone. A won episode whose greedy rollout also won adds to B a trajectory the policy already
plays; one whose greedy rollout did not is what the search found beyond the policy. The greedy
rollout stops at the horizon, so "greedy lost" counts a few wins longer than max_depth + 1 steps.
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

from mctsep.search.tree import ROOT, Tree


def greedy_won(tree: Tree) -> bool:
    root = tree.nodes[ROOT]
    top = tree.nodes[max(root.children, key=lambda i: tree.nodes[i].prior)]
    return top.won or bool(top.rollouts and top.rollouts[0].won)


def main() -> None:
    counts: Counter[tuple[bool, bool]] = Counter()
    for path in sorted(Path(sys.argv[1], "trees").glob("*.json*")):
        tree = Tree.load(path)
        counts[(bool(tree.stats.get("won", 0.0)), greedy_won(tree))] += 1
    print("| search's episode | greedy rollout from the root won | lost |")
    print("|---|---|---|")
    for won in (True, False):
        print(f"| {'won' if won else 'lost'} | {counts[(won, True)]} | {counts[(won, False)]} |")
    print(f"trees: {sum(counts.values())}")


if __name__ == "__main__":
    main()
