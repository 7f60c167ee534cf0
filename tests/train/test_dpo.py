"""DPO stage: the margin rises, every reference mode is the reference it claims, bad rows fail."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from peft import LoraConfig, get_peft_model

from mctsep.core.errors import TrainError
from mctsep.policy.backends.hf.loading import load_model
from mctsep.train.dpo import concat_adapters, train_dpo
from mctsep.train.output import LOG_FILE
from mctsep.train.preference import flips, preference_accuracy, preference_metrics
from mctsep.train.sft import train_sft
from tests.train.conftest import dpo_rows, sft_rows, tiny_config


@pytest.fixture(scope="module")
def sft_adapter(base_model, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sft") / "adapter"
    train_sft(base_model, sft_rows(), out, tiny_config(max_steps=6))
    return out


def test_dpo_raises_margin_and_accuracy(base_model, tmp_path):
    rows = dpo_rows()
    before = preference_metrics(base_model, None, rows)
    assert before.margin == pytest.approx(0.0, abs=1e-6)  # policy == reference
    result = train_dpo(base_model, rows, tmp_path / "dpo", tiny_config(max_steps=6))
    after = preference_metrics(base_model, result.adapter, rows)
    assert after.margin > 5.0 and after.margin_accuracy == 1.0
    assert after.gap == pytest.approx(before.gap + after.margin, abs=1e-3)
    assert after.accuracy >= before.accuracy
    assert preference_accuracy(base_model, result.adapter, rows) == after.accuracy
    normalized = preference_accuracy(base_model, result.adapter, rows, length_normalized=True)
    assert normalized == after.normalized_accuracy
    # TRL's logged numbers are in the log: loss falls, margins rise
    log = json.loads((result.adapter / LOG_FILE).read_text())
    steps = [e for e in log["log_history"] if "loss" in e]
    assert steps[0]["loss"] == pytest.approx(0.6931, abs=1e-3)  # log(2): pi == pi_ref
    assert steps[-1]["loss"] < 0.1
    assert steps[-1]["rewards/margins"] > steps[0]["rewards/margins"]
    assert "rewards/accuracies" in steps[-1]


def test_rpo_alpha_adds_the_chosen_nll(base_model, tmp_path):
    """train.rpo_alpha adds alpha x the chosen side's mean token NLL to DPO's loss (TRL's "sft"
    loss): the first step's loss is log 2 plus that term, and training keeps the chosen actions
    more probable than plain DPO does from the same start."""
    from mctsep.policy.backends.hf.loading import load_model as load
    from mctsep.train.preference import completion_logps

    rows = dpo_rows()
    loaded = load(base_model, None, device="cpu", dtype="float32")
    scored = [completion_logps(loaded, r["prompt"], [r["chosen"]])[0] for r in rows]
    # one batch of every row: TRL's sft term is the mean NLL over all chosen tokens
    token_nll = -sum(lp for lp, _ in scored) / sum(n for _, n in scored)
    chosen: dict[float, float] = {}
    for alpha in (0.0, 1.0):
        result = train_dpo(base_model, rows, tmp_path / str(alpha),
                           tiny_config(max_steps=4, rpo_alpha=alpha))
        first = [e["loss"] for e in result.log_history if "loss" in e][0]
        assert first == pytest.approx(0.6931 + alpha * token_nll, abs=2e-3)
        tuned = load(base_model, result.adapter, device="cpu", dtype="float32")
        chosen[alpha] = sum(completion_logps(tuned, r["prompt"], [r["chosen"]])[0][0]
                            for r in rows)
    assert chosen[1.0] > chosen[0.0] + 1.0


@pytest.mark.parametrize("mode", ["base", "start", "start_copy"])
def test_reference_modes(base_model, sft_adapter, tmp_path, mode):
    rows = dpo_rows()
    config = tiny_config(max_steps=3, reference=mode)
    result = train_dpo(base_model, rows, tmp_path / mode, config, adapter=sft_adapter)
    first = next(e for e in result.log_history if "loss" in e)
    reference = None if mode == "base" else sft_adapter
    if mode == "base":
        # pi_ref = base: the SFT adapter's shift is already in the first step's rewards
        sft_vs_base = preference_metrics(base_model, sft_adapter, rows)
        assert first["rewards/margins"] == pytest.approx(0.5 * sft_vs_base.margin, rel=1e-3)
        assert abs(first["rewards/chosen"]) > 0.1
    else:
        # pi_ref = the policy at the start: rewards are exactly 0 before the first update
        assert first["rewards/chosen"] == pytest.approx(0.0, abs=1e-5)
        assert first["loss"] == pytest.approx(0.6931, abs=1e-3)
    after = preference_metrics(base_model, result.adapter, rows, reference)
    assert after.margin > 1.0
    adapter_config = json.loads((result.adapter / "adapter_config.json").read_text())
    assert adapter_config["r"] == (32 if mode == "start" else 16)
    assert json.loads((result.adapter / LOG_FILE).read_text())["reference"] == mode
    assert sorted(p.name for p in tmp_path.iterdir()) == [mode]


def _random_adapter(base: Path, folder: Path, seed: int, on: Path | None = None) -> Path:
    """A LoRA with non-zero B (PEFT's default init is a no-op), on base (+ ``on`` merged)."""
    torch.manual_seed(seed)
    model = load_model(base, on, device="cpu").model
    model.requires_grad_(True)
    peft = get_peft_model(model, LoraConfig(
        r=4, lora_alpha=8, target_modules="all-linear", init_lora_weights=False
    ))
    peft.save_pretrained(folder)
    return folder


def test_concat_equals_stacking(base_model, tmp_path):
    first = _random_adapter(base_model, tmp_path / "first", 1)
    second = _random_adapter(base_model, tmp_path / "second", 2, on=first)
    concat_adapters(base_model, torch.float32, first, second, tmp_path / "both")
    ids = torch.tensor([[5, 17, 42, 99, 7, 300]])
    from peft import PeftModel

    stacked = PeftModel.from_pretrained(load_model(base_model, first, device="cpu").model, second)
    expected = stacked(input_ids=ids).logits
    got = load_model(base_model, tmp_path / "both", device="cpu").model(input_ids=ids).logits
    plain = load_model(base_model, None, device="cpu").model(input_ids=ids).logits
    assert (expected - plain).abs().max() > 1e-2  # the adapters do something
    torch.testing.assert_close(got, expected, atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda r: r.pop("rejected"), "lacks rejected"),
        (lambda r: r.update(rejected=r["chosen"]), "same chosen and rejected"),
        (lambda r: r.update(chosen=[{"role": "user", "content": "x"}]), "assistant message"),
        (lambda r: r.update(prompt="text"), "list of chat messages"),
    ],
)
def test_bad_dpo_rows(base_model, tmp_path, mutate, message):
    rows = dpo_rows()
    mutate(rows[2])
    with pytest.raises(TrainError, match=message) as info:
        train_dpo(base_model, rows, tmp_path / "x", tiny_config())
    assert "row 2" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(TrainError, match="empty"):
        train_dpo(base_model, [], tmp_path / "x", tiny_config())


def test_dpo_trims_long_rows(base_model, tmp_path):
    from tests.train.test_long_rows import long_row

    long = long_row()
    row = {"prompt": long["prompt"], "chosen": long["completion"],
           "rejected": [{"role": "assistant", "content": "inventory"}]}
    result = train_dpo(
        base_model, [row, *dpo_rows()[:2]], tmp_path / "d", tiny_config(max_length=600, max_steps=1)
    )
    assert result.rows.trimmed == 1 and result.rows.longest <= 600


def test_precomputed_reference_trains_the_same(base_model, sft_adapter, tmp_path, monkeypatch):
    """Reference log-probs computed once up front give the losses of computing them per step."""
    from trl import DPOTrainer

    calls = []
    original = DPOTrainer.compute_ref_log_probs

    def counted(self, model, inputs):
        calls.append(precompute)
        return original(self, model, inputs)

    monkeypatch.setattr(DPOTrainer, "compute_ref_log_probs", counted)
    rows = dpo_rows()
    logs = {}
    for precompute in (False, True):
        config = tiny_config(max_steps=None, dpo_epochs=2.0, reference="start",
                             precompute_reference=precompute)
        result = train_dpo(base_model, rows, tmp_path / str(precompute), config,
                           adapter=sft_adapter)
        logs[precompute] = [e["loss"] for e in result.log_history if "loss" in e]
    assert len(logs[True]) == 2 * -(-len(rows) // 6)  # dpo_epochs 2: two passes of batch 6
    assert logs[True] == pytest.approx(logs[False], abs=1e-4)
    assert logs[True][-1] < logs[True][0]
    # precomputed: one reference pass over the rows (the per-step path computes it inline)
    assert calls.count(True) == len(logs[True]) // 2 and calls.count(False) == 0


def test_precompute_refuses_base_reference(base_model, sft_adapter, tmp_path):
    config = tiny_config(reference="base", precompute_reference=True)
    with pytest.raises(TrainError, match="precompute_reference.*'start'"):
        train_dpo(base_model, dpo_rows(), tmp_path / "x", config, adapter=sft_adapter)
    assert not (tmp_path / "x").exists()


def test_flips_pair_two_measurements_of_the_same_rows():
    assert flips([0.5, -0.2, 0.0, 1.0], [0.4, 0.3, 0.1, -1.0]) == {"to_right": 2, "to_wrong": 1}
    with pytest.raises(ValueError):
        flips([0.1], [0.1, 0.2])
