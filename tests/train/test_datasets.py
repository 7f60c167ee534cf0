"""Reading dataset rows back."""

from __future__ import annotations

import gzip
from pathlib import Path

from mctsep.train.datasets import read_jsonl, write_jsonl


def test_jsonl_rows_read_back_plain_and_gzipped(tmp_path: Path) -> None:
    rows = [{"a": 1}, {"a": 2}]
    write_jsonl(tmp_path / "rows.jsonl", rows)
    assert read_jsonl(tmp_path / "rows.jsonl") == rows
    path = tmp_path / "rows.jsonl.gz"
    with gzip.open(path, "wt") as fh:
        fh.write('{"a": 1}\n\n{"a": 2}\n')  # blank lines are skipped
    assert read_jsonl(path) == rows


def test_rows_under_a_token_budget_are_the_policys_own_prompts(base_model: Path) -> None:
    """policy.history_tokens: every SFT and DPO prompt is the prompt the policy renders for
    that state, budget applied (and per step even without the candidate list)."""
    from mctsep.config import PolicyConfig
    from mctsep.core.state import State
    from mctsep.policy.backends.hf.policy import HFPolicy
    from mctsep.search.extract import Preference, Trajectory
    from mctsep.train.datasets import dpo_rows, sft_rows
    from tests.policy.helpers import CANDIDATES, states
    from tests.search.fakes import TASK

    final = states()[-1]
    plain = HFPolicy.renderer(PolicyConfig(model=str(base_model)))
    head = len(plain.prefix_ids(State(final.goal, final.observation)))
    budget = (head + len(plain.prefix_ids(final))) // 2
    for listed in (True, False):
        cfg = PolicyConfig(model=str(base_model), history_tokens=budget, list_candidates=listed)
        renderer = HFPolicy.renderer(cfg)
        offered = tuple(tuple(CANDIDATES) for _ in final.history)
        rows = sft_rows([Trajectory(TASK, final, offered, "tree")], cfg)
        assert len(rows) == len(final.history)  # one row per step
        for t, row in enumerate(rows):
            before = State(final.goal, final.observation, final.history[:t])
            assert row["prompt"] == renderer.messages(before, CANDIDATES)
            assert len(renderer.prefix_ids(before)) <= budget
        trimmed = [r for r in rows if len(r["prompt"]) < 2 + 2 * r["step"]]  # pairs left out
        assert trimmed, "the budget must bite on this trajectory"
        pair = Preference(TASK, final, tuple(CANDIDATES), "look", "inventory", 0.5, 0.0, 1, 1, 0)
        assert dpo_rows([pair], cfg)[0]["prompt"] == renderer.messages(final, CANDIDATES)
