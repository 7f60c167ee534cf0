"""Held-out preference scoring (``train.preference``): a pair's prompt runs once and each reply
from its cache, giving the log-probs of a plain forward per sequence; a reference computed once
gives the margins a fresh one does."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from mctsep.policy.backends.hf.loading import load_model
from mctsep.train.preference import completion_logps, preference_metrics, reference_gaps
from mctsep.train.rows import chat_ids, common_prefix
from tests.train.conftest import dpo_rows


def plain_logps(loaded, prompt, reply) -> tuple[float, int]:
    """One whole forward of prompt + reply, as the scoring was before the shared prefix."""
    prompt_ids = chat_ids(loaded.tokenizer, prompt, generation_prompt=True)
    ids = chat_ids(loaded.tokenizer, prompt + reply)
    start = common_prefix(prompt_ids, ids)
    with torch.inference_mode():
        logits = loaded.model(input_ids=torch.tensor([ids])).logits[0].float()
    logps = torch.log_softmax(logits[start - 1:-1], dim=-1)
    return float(logps.gather(1, torch.tensor(ids[start:])[:, None]).sum()), len(ids) - start


def test_shared_prefix_scores_equal_a_plain_forward_per_reply(base_model: Path) -> None:
    loaded = load_model(base_model, None, device="cpu", dtype="float32")
    for row in dpo_rows():
        replies = [row["chosen"], row["rejected"], row["chosen"]]  # a third: the crop held
        got = completion_logps(loaded, row["prompt"], replies)
        want = [plain_logps(loaded, row["prompt"], r) for r in replies]
        for (g, n), (w, m) in zip(got, want, strict=True):
            assert n == m and g == pytest.approx(w, abs=1e-4)
        assert got[0] == got[2]  # the cache went back to the prompt after each reply


def test_a_reference_scored_once_gives_the_margins_of_a_fresh_one(base_model: Path) -> None:
    rows = dpo_rows()
    reference = reference_gaps(base_model, None, rows)
    assert len(reference) == len(rows)
    fresh = preference_metrics(base_model, None, rows)
    reused = preference_metrics(base_model, None, rows, reference=reference)
    assert reused == fresh and fresh.margin == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(Exception, match="reference gaps for"):
        preference_metrics(base_model, None, rows, reference=reference[:-1])


def test_a_reference_that_is_the_scored_adapter_costs_no_second_pass(
    base_model: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """DPO's "start" reference before training is the start adapter itself: margin 0, from the
    policy's own gaps (a WebShop pass over the held-out pairs takes minutes on a CPU)."""
    import mctsep.train.preference as preference

    rows = dpo_rows()
    fresh = preference_metrics(base_model, None, rows, reference=reference_gaps(base_model, None,
                                                                                rows))

    def no_second_pass(*args, **kwargs):
        raise AssertionError("the reference was scored again")

    monkeypatch.setattr(preference, "reference_gaps", no_second_pass)
    same = preference_metrics(base_model, None, rows, reference_adapter=None)
    assert same == fresh and same.margin == 0 and same.margin_accuracy == 0
