"""``loop.lr_decay``: iteration i's SFT on B and DPO train at ``lr_decay ** (i - 1)`` times
``train``'s learning rates; iteration 1 and the w/o B ablation at ``train``'s own. A branch
changing only the decay keeps iteration 2's search."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mctsep.branch import check_changes, redone, stale_timing
from mctsep.config import RunConfig, TrainConfig
from mctsep.config.loading import with_introduced
from mctsep.core.atomic import write_json
from mctsep.core.layout import RunLayout
from mctsep.pipeline import Pipeline
from mctsep.train.datasets import read_jsonl, write_jsonl
from mctsep.train.sft import train_sft
from tests.test_pipeline_b_scope import scoped

DECAY = {"loop.lr_decay": (1.0, 0.5)}


def decayed(base_model: Path, decay: float) -> RunConfig:
    cfg = scoped(base_model, "iteration")
    return cfg.model_copy(update={"loop": cfg.loop.model_copy(update={"lr_decay": decay})})


def test_scaled_multiplies_both_stages_rates_and_keeps_an_unset_dpo_rate_unset() -> None:
    train = TrainConfig(learning_rate=4e-4, dpo_learning_rate=1e-4)
    half = train.scaled(0.5)
    assert (half.learning_rate, half.dpo_learning_rate) == (2e-4, 5e-5)
    assert TrainConfig(learning_rate=4e-4).scaled(0.25).dpo_learning_rate is None
    assert train.scaled(1.0) is train


def test_each_later_iteration_trains_at_the_decayed_rate(base_model: Path, tmp_path: Path) -> None:
    pipeline = Pipeline(decayed(base_model, 0.5), tmp_path / "run")
    rate = pipeline.cfg.train.learning_rate
    assert [pipeline.train_config(i).learning_rate for i in (1, 2, 3)] == [
        rate, rate / 2, rate / 4]
    # b_epochs still applies on top of the scaled rates
    assert pipeline.train_config(2).for_b().learning_rate == rate / 2


def test_an_old_config_without_the_key_keeps_every_iterations_rate() -> None:
    data = RunConfig().model_dump(mode="json")
    del data["loop"]["lr_decay"]
    assert RunConfig.model_validate(with_introduced(data)).loop.lr_decay == 1.0


@pytest.mark.parametrize("bad", [0.0, 1.5])
def test_a_decay_outside_0_to_1_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="lr_decay"):
        RunConfig.model_validate({"loop": {"lr_decay": bad}})


@pytest.mark.slow
def test_iteration_2s_sft_on_b_trains_at_the_decayed_rate(
    base_model: Path, tmp_path: Path
) -> None:
    cfg = decayed(base_model, 0.5)
    root = tmp_path / "run"
    layout, said = RunLayout(root), []
    pipeline = Pipeline(cfg, root, say=said.append)
    pipeline.expert_rows_file()  # the generated games' walkthroughs stand in for B's rows
    rows = read_jsonl(layout.iteration(0) / "expert_sft.jsonl")[:2]
    write_jsonl(layout.search(2) / "sft.jsonl", rows)
    write_json(layout.search(2) / "summary.json", [])
    train_sft(str(base_model), rows, layout.adapter(1), cfg.train)  # iteration 1's hand-on
    pipeline.sft_on_b(2)
    half = cfg.train.learning_rate / 2
    assert f"iteration 2: SFT on 2 rows of B at learning rate {half:.3g}" in said
    log = json.loads((layout.iteration(2) / "sft_log.json").read_text())
    rates = [entry["learning_rate"] for entry in log if "learning_rate" in entry]
    assert rates and rates == pytest.approx([half] * len(rates))  # the tiny preset: constant


def test_a_branch_changing_the_decay_keeps_iteration_2s_search(tmp_path: Path) -> None:
    check_changes(DECAY)  # a branch may change it
    layout = RunLayout(tmp_path)
    for folder in (layout.adapter(1), layout.search(2), layout.adapter_sft(2), layout.eval(2)):
        folder.mkdir(parents=True)
    stale = redone(layout, DECAY)
    assert layout.adapter_sft(2) in stale and layout.eval(2) in stale
    assert layout.search(2) not in stale
    assert not [p for p in stale if p.is_relative_to(layout.iteration(1))]
    assert not stale_timing("iteration 2: search", DECAY)
    assert stale_timing("iteration 2: SFT on B", DECAY)
