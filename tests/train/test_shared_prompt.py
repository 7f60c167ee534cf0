"""Each DPO pair's prompt run once gives TRL's log-probs and gradients, on fewer tokens; a batch
it cannot share runs as it is; DPO trained either way ends with the same adapter."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from peft import LoraConfig, get_peft_model
from safetensors.torch import load_file
from transformers import AutoModelForCausalLM
from trl.trainer.utils import add_fused_lm_head

from mctsep.train import shared_prompt
from mctsep.train.dpo import train_dpo
from mctsep.train.shared_prompt import common_prefix, labels_only_lm_head, shared_prompt_forward
from tests.train.conftest import dpo_rows, tiny_config


def _lora_model(base_model: Path) -> torch.nn.Module:
    """The tiny Llama as TRL's DPOTrainer holds it: fused LM head, then a trainable LoRA with
    weights away from zero (a fresh LoRA's B is zero and would hide a wrong gradient)."""
    torch.manual_seed(0)
    model = AutoModelForCausalLM.from_pretrained(base_model, dtype=torch.float32)
    add_fused_lm_head(model)
    peft = get_peft_model(model, LoraConfig(r=4, lora_alpha=8, target_modules="all-linear"))
    with torch.no_grad():
        for name, param in peft.named_parameters():
            if "lora_" in name:
                param.normal_(0, 0.2)
    return peft


def _pairs(prompts: list[list[int]], chosen: list[list[int]],
           rejected: list[list[int]]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """input_ids, attention_mask and labels as TRL's preference collator lays them out:
    [chosen rows; rejected rows], prompt + completion, right-padded, prompt labels -100."""
    rows = [p + c for p, c in zip(prompts, chosen, strict=True)]
    rows += [p + r for p, r in zip(prompts, rejected, strict=True)]
    starts = [len(p) for p in prompts] * 2
    width = max(map(len, rows))
    ids = torch.zeros(len(rows), width, dtype=torch.long)
    mask = torch.zeros_like(ids)
    labels = torch.full_like(ids, -100)
    for i, (row, start) in enumerate(zip(rows, starts, strict=True)):
        ids[i, : len(row)] = torch.tensor(row)
        mask[i, : len(row)] = 1
        labels[i, start: len(row)] = ids[i, start: len(row)]
    return ids, mask, labels


def _log_probs_and_grads(model: torch.nn.Module, ids: torch.Tensor, mask: torch.Tensor,
                         labels: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    model.zero_grad()
    out = model(input_ids=ids, attention_mask=mask, labels=labels, fused_lm_head=True)
    # a DPO-like loss: chosen up, rejected down, so both halves carry gradient
    per_row = out.log_probs.sum(dim=1)
    n = ids.size(0) // 2
    (per_row[n:].sum() - per_row[:n].sum()).backward()
    grads = {k: p.grad.detach().clone() for k, p in model.named_parameters()
             if p.requires_grad}
    return out.log_probs.detach(), grads


def _tokens_seen(model: torch.nn.Module) -> tuple[list[int], object]:
    seen: list[int] = []
    embed = model.get_base_model().base_model.embed_tokens
    handle = embed.register_forward_hook(lambda _m, args, _o: seen.append(args[0].numel()))
    return seen, handle


@pytest.fixture
def batch() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    prompts = [torch.randint(3, 60, (n,), generator=g).tolist() for n in (40, 23)]
    # pair 0 also shares its completion's first token ("click[" in a real row)
    chosen = [[7, 11, 12], [30, 31, 32, 33, 34]]
    rejected = [[7, 15, 16, 17, 18], [41]]
    return _pairs(prompts, chosen, rejected)


def test_sharing_the_prompt_gives_the_same_log_probs_and_gradients_on_fewer_tokens(
    base_model: Path, batch: tuple[torch.Tensor, torch.Tensor, torch.Tensor]
) -> None:
    model = _lora_model(base_model)
    ids, mask, labels = batch
    assert [common_prefix(ids, mask, a, a + 2) for a in (0, 1)] == [41, 23]
    seen, handle = _tokens_seen(model)
    plain_lp, plain_grads = _log_probs_and_grads(model, ids, mask, labels)
    plain_tokens = sum(seen)
    seen.clear()
    backbone = model.get_base_model().base_model
    with shared_prompt_forward(backbone):
        shared_lp, shared_grads = _log_probs_and_grads(model, ids, mask, labels)
    handle.remove()
    assert "forward" not in vars(backbone)  # the class's own forward again
    # 4 rows of 45 (the longest) before; now each prefix once, each row's suffix to its pair's
    # width: 41 + 2 * (45 - 41) and 23 + 2 * (28 - 23)
    assert (plain_tokens, sum(seen)) == (180, 82)
    assert (shared_lp != 0).sum() == (labels[:, 1:] != -100).sum()
    torch.testing.assert_close(shared_lp, plain_lp, atol=1e-5, rtol=1e-4)
    assert shared_grads.keys() == plain_grads.keys() and len(plain_grads) > 0
    for name, grad in plain_grads.items():
        assert grad.abs().max() > 0, name
        # float32 sums in another order: a wrong gradient would be off by its own size
        torch.testing.assert_close(shared_grads[name], grad, atol=1e-4, rtol=1e-3)


def test_the_lm_head_scores_only_labelled_positions_on_a_cpu_within_the_block(
    base_model: Path, batch: tuple[torch.Tensor, torch.Tensor, torch.Tensor],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import trl.trainer.utils as trl_utils

    model = _lora_model(base_model)
    ids, mask, labels = batch
    scored: list[int] = []
    apply = trl_utils._ChunkedLogProbFunction.apply

    def counted(hidden: torch.Tensor, *args: object) -> object:
        scored.append(hidden.size(0))
        return apply(hidden, *args)

    monkeypatch.setattr(trl_utils._ChunkedLogProbFunction, "apply", counted)
    with torch.no_grad():
        plain = model(input_ids=ids, attention_mask=mask, labels=labels, fused_lm_head=True)
        with labels_only_lm_head():
            compact = model(input_ids=ids, attention_mask=mask, labels=labels,
                            fused_lm_head=True)
        after = model(input_ids=ids, attention_mask=mask, labels=labels, fused_lm_head=True)
    labelled = int((labels[:, 1:] != -100).sum())
    assert scored == [4 * (ids.size(1) - 1), labelled, 4 * (ids.size(1) - 1)]
    torch.testing.assert_close(compact.log_probs, plain.log_probs, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(after.log_probs, plain.log_probs)


def test_a_batch_without_common_prefixes_runs_the_plain_forward(base_model: Path) -> None:
    model = _lora_model(base_model)
    ids, mask, labels = _pairs([[5, 6, 7], [8, 9]], [[10], [11]], [[12], [13]])
    ids[2, 0] = 50  # the first pair's rejected row starts elsewhere: nothing to share
    seen, handle = _tokens_seen(model)
    with torch.no_grad():
        plain = model(input_ids=ids, attention_mask=mask, labels=labels, fused_lm_head=True)
        with shared_prompt_forward(model.get_base_model().base_model):
            shared = model(input_ids=ids, attention_mask=mask, labels=labels, fused_lm_head=True)
            odd = model(input_ids=ids[:3], attention_mask=mask[:3], labels=labels[:3],
                        fused_lm_head=True)  # not pairs: as it is
    handle.remove()
    torch.testing.assert_close(shared.log_probs, plain.log_probs, atol=1e-5, rtol=1e-4)
    assert odd.log_probs.shape == (3, ids.size(1) - 1)
    assert seen[1:3] == [2 * 4, 2]  # pair 0 whole (4 tokens a row); pair 1: its prompt once


def test_dpo_with_and_without_the_shared_prompt_trains_the_same_adapter(
    base_model: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pairs_shared: list[int] = []

    def counted(*args: object) -> int:
        pairs_shared.append(1)
        return common_prefix(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(shared_prompt, "common_prefix", counted)
    weights, calls = [], []
    for shared in (True, False):
        config = tiny_config(max_steps=3, dpo_shared_prompt=shared, precompute_reference=True)
        train_dpo(base_model, dpo_rows(), tmp_path / str(shared), config)
        weights.append(load_file(tmp_path / str(shared) / "adapter_model.safetensors"))
        calls.append(len(pairs_shared))
    # reference pass and training shared the prompt; the run without it never looked
    assert calls[0] >= 2 * len(dpo_rows()) and calls[1] == calls[0]
    assert weights[0].keys() == weights[1].keys()
    moved = 0.0
    for key, value in weights[0].items():
        torch.testing.assert_close(value.float(), weights[1][key].float(), atol=1e-5, rtol=1e-4)
        moved = max(moved, value.float().abs().max().item())
    assert moved > 0
