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

from mctsep.search.extract import greedy_path, success_trajectories
from mctsep.search.tree import Tree


def greedy_won(tree: Tree) -> bool:
    """The greedy path (extract.greedy_path, what search.b_rule beyond_greedy drops) is one of
    the tree's winning trajectories."""
    path = greedy_path(tree)
    return path is not None and any(t.actions == path for t in success_trajectories(tree))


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
