"""``loop.carry``: which adapter an iteration hands to the next. Under "after_sft_on_b" the
second iteration's search and its SFT on B start from the first's SFT-on-B adapter, not from
its DPO adapter; a branch that changes only the carry keeps all of iteration 1."""

from __future__ import annotations

from pathlib import Path

import pytest

from mctsep.branch import redone, stale_timing
from mctsep.config import RunConfig
from mctsep.core.layout import RunLayout
from mctsep.pipeline import Pipeline
from tests.search.fakes import PlanGuide
from tests.test_loop import run_config

CARRY = {"loop.carry": ("after_dpo", "after_sft_on_b")}


def two_iterations(base_model: Path, carry: str) -> RunConfig:
    cfg = run_config(base_model)
    return cfg.model_copy(update={"loop": cfg.loop.model_copy(
        update={"iterations": 2, "carry": carry})})


@pytest.mark.parametrize(("carry", "handed"), [("after_dpo", "adapter"),
                                               ("after_sft_on_b", "adapter_sft")])
def test_iteration_2_reads_the_adapter_the_carry_names(
    base_model: Path, tmp_path: Path, carry: str, handed: str
) -> None:
    pipeline = Pipeline(two_iterations(base_model, carry), tmp_path / "run")
    layout = RunLayout(tmp_path / "run")
    expected = getattr(layout, handed)(1)
    needs = {s.name: s.needs for s in pipeline.plan()}
    assert expected in needs["iteration 2: search"]
    assert expected in needs["iteration 2: SFT on B"]
    # iteration 1 starts from expert SFT under either carry
    assert layout.adapter(0) in needs["iteration 1: search"]
    assert pipeline.handed(0) == layout.adapter(0) and pipeline.handed(1) == expected


def test_the_search_of_iteration_2_plays_the_sft_on_b_adapter(
    base_model: Path, tmp_path: Path
) -> None:
    root = tmp_path / "run"
    layout = RunLayout(root)
    for adapter in (layout.adapter(1), layout.adapter_sft(1)):
        adapter.mkdir(parents=True)  # the factory below loads nothing from them
    asked: list[Path | None] = []
    guide = PlanGuide({})

    def factory(adapter: Path | None) -> PlanGuide:
        asked.append(adapter)
        return guide

    cfg = two_iterations(base_model, "after_sft_on_b")
    cfg = cfg.model_copy(update={"loop": cfg.loop.model_copy(update={"search_tasks": 1})})
    Pipeline(cfg, root, say=lambda _m: None, policy_factory=factory).search(2)
    assert asked and set(asked) == {layout.adapter_sft(1)}
    assert (layout.search(2) / "summary.json").is_file()


def test_a_branch_changing_the_carry_keeps_iteration_1_and_redoes_iteration_2(
    tmp_path: Path
) -> None:
    layout = RunLayout(tmp_path)
    kept = [layout.adapter(1), layout.adapter_sft(1), layout.eval(1), layout.eval_sft(1),
            layout.without_b]
    for folder in (*kept, layout.search(2)):
        folder.mkdir(parents=True)
    stale = redone(layout, CARRY)
    assert layout.iteration(2) in stale
    assert not [p for p in stale if p in kept or p.is_relative_to(layout.iteration(1))]
    assert layout.without_b.parent not in stale
    for stage in ("iteration 1: SFT on B", "iteration 1: DPO on P",
                  "iteration 1: eval after DPO", "ablation w/o B: eval"):
        assert not stale_timing(stage, CARRY), stage
    assert stale_timing("iteration 2: search", CARRY)
    # with a DPO change beside it, iteration 1's DPO is redone as before
    both = {**CARRY, "train.rpo_alpha": (0.0, 1.0)}
    assert layout.adapter(1) in redone(layout, both)
    assert stale_timing("iteration 1: DPO on P", both)
