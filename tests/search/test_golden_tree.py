"""A whole search on the fake world, serialised, against a committed file.

Why: reorganising the package (moving modules, renaming) must not change a single decision of
the search. The golden file was written by the code before the reorganisation; this test is the
guard that every later change keeps the search's output byte for byte (timings aside).
Regenerate deliberately with ``MCTSEP_WRITE_GOLDEN=1 pytest tests/search/test_golden_tree.py``.
Regenerated once on 2026-12-17 (issue #16) when nodes gained per-horizon estimates, rollouts
their horizon, stats the critic's verdicts, and P its "comparable" rule: with those fields left
out, the new tree and its paper-rule P were checked equal to the file before.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from mctsep.config import SearchConfig
from mctsep.search.extract import preference_pairs, success_trajectories
from mctsep.search.mcts import MCTS
from tests.search.fakes import TASK, FakeEnv, FakePolicy

GOLDEN = Path(__file__).parent / "golden" / "fake_door_tree.json"
MISLEADING = {"go b": 2.0, "go a": 1.5, "take key": 3.0, "open door": 3.0}


def golden_search() -> dict:
    cfg = SearchConfig(simulations=3, max_depth=4, width=3, max_moves=6, seed=7,
                       expansion="sample", gamma=0.9)
    tree = MCTS(FakeEnv(max_steps=6), FakePolicy(MISLEADING, critic_value=0.8), cfg).search(TASK)
    data = tree.to_json()
    data["stats"] = {k: v for k, v in data["stats"].items() if k != "seconds"}
    data["task"].pop("env", None)  # the fake task's env name is not the search's output
    data["B"] = [list(t.actions) for t in success_trajectories(tree)]
    data["P"] = [[list(p.state.actions), p.chosen, p.rejected, p.q_chosen, p.q_rejected]
                 for p in preference_pairs(tree, 0.0, 1, rule="paper")]
    data["P_comparable"] = [
        [list(p.state.actions), p.chosen, p.rejected, p.horizon, p.outcome_chosen,
         p.outcome_rejected] for p in preference_pairs(tree, 0.0, 1, rule="comparable")]
    return json.loads(json.dumps(data))


def test_search_on_the_fake_world_equals_the_committed_tree() -> None:
    got = golden_search()
    if os.environ.get("MCTSEP_WRITE_GOLDEN"):
        GOLDEN.parent.mkdir(exist_ok=True)
        GOLDEN.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    want = json.loads(GOLDEN.read_text())
    assert got["B"] and got["P"], "the golden search must exercise both B and P"
    assert got == want
