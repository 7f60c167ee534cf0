"""How well a policy ranks the preference pairs: accuracy and DPO's log-ratio margin.

A completion's log-likelihood is the sum of its token log-probs given the prompt, tokenised the
way TRL tokenises DPO rows (the chat template on prompt + reply; the reply starts where that and
the prompt with the generation prompt diverge), so these numbers are the quantities the DPO loss
sees. The policy's own scoring (``policy/hf.py``) works on ``State`` objects, not messages, and
length-normalises; ``normalized_accuracy`` is that ranking's accuracy.

A pair's prompt runs once, its K/V cache kept, and each reply runs from it with
``logits_to_keep`` covering the reply only: no padding, and the vocabulary-sized logits are never
built for the prompt.

Vision rows (a vision-language policy's) are tokenised by TRL's own vision preference collator,
the one DPO trains with, and the model (its processor in ``LoadedModel.tokenizer``) gets the
row's images with them; chosen and rejected go in one padded forward, the model placing every
token itself (Qwen2-VL's multimodal positions).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from mctsep.core.errors import TrainError
from mctsep.policy.backends.hf.loading import LoadedModel, load_model, resolve_model_path
from mctsep.policy.base import PolicyError
from mctsep.train import vision
from mctsep.train.dpo import clean_dpo_rows
from mctsep.train.rows import Message, chat_ids, common_prefix


@dataclass(frozen=True)
class PreferenceMetrics:
    rows: int
    # fraction of rows where log pi(chosen) > log pi(rejected)
    accuracy: float
    # mean of log pi(chosen) - log pi(rejected) (summed token log-probs)
    gap: float
    # mean of [log pi/pi_ref](chosen) - [log pi/pi_ref](rejected) = gap - reference gap
    margin: float
    # fraction of rows with a positive margin (TRL's rewards/accuracies)
    margin_accuracy: float
    # accuracy with per-token log-probs: the policy ranks its candidates this way when it acts
    normalized_accuracy: float
    # each row's summed gap, in row order: two measurements of the same rows can be paired
    row_gaps: tuple[float, ...]


def completion_logps(
    loaded: LoadedModel, prompt: list[Message], replies: Sequence[list[Message]]
) -> list[tuple[float, int]]:
    """(summed log-prob, token count) of each reply after ``prompt``.

    The tokens every reply's sequence shares with the prompt run once, with their K/V cache
    kept; each reply then runs only from there, the cache cropped back after it. Why: a WebShop
    prompt is ~3,000 tokens and a reply ~10, so scoring a pair was two forwards of the prompt;
    held-out preference metrics (twice a DPO stage) took 25 minutes for 121 pairs on a 2-core
    CPU. A causal model's states over a prefix depend on the prefix alone, so the log-probs are
    the plain forward's up to float rounding (tests/train/test_preference.py)."""
    tokenizer, model = loaded.tokenizer, loaded.model
    prompt_ids = chat_ids(tokenizer, prompt, generation_prompt=True)
    sequences = []
    for reply in replies:
        ids = chat_ids(tokenizer, prompt + reply)
        start = common_prefix(prompt_ids, ids)
        if len(ids) - start <= 0:
            raise TrainError("a reply renders to no tokens after its prompt")
        sequences.append((ids, start))
    # the cached prefix stops a token short of the first reply token: that token's logit
    # comes from the position before it, which the reply's own pass must hold
    shared = min(start for _, start in sequences) - 1
    cache = None
    if shared >= 1:
        head = torch.tensor([prompt_ids[:shared]], device=loaded.device)
        with torch.inference_mode():
            cache = model(input_ids=head, use_cache=True).past_key_values
    out = []
    for ids, start in sequences:
        n = len(ids) - start
        offset = shared if cache is not None else 0
        inputs = torch.tensor([ids[offset:]], device=loaded.device)
        with torch.inference_mode():
            logits = model(input_ids=inputs, past_key_values=cache, use_cache=cache is not None,
                           logits_to_keep=n + 1).logits[0, :-1].float()
        if cache is not None:
            cache.crop(shared - cache.get_seq_length())  # back to the prefix (a negative count)
        logps = torch.log_softmax(logits, dim=-1)
        targets = torch.tensor(ids[start:], device=loaded.device)
        out.append((float(logps.gather(1, targets[:, None]).sum()), n))
    return out


def vision_logps(loaded: LoadedModel, row: dict[str, Any]) -> list[tuple[float, int]]:
    """(summed log-prob, token count) of a vision row's chosen and rejected replies, the
    sequences built by TRL's ``DataCollatorForVisionPreference`` (module docstring)."""
    from trl.trainer.dpo_trainer import DataCollatorForVisionPreference

    example = vision.vision_dataset([{k: row[k] for k in ("prompt", "chosen", "rejected",
                                                          vision.IMAGES)}])[0]
    batch = DataCollatorForVisionPreference(processor=loaded.tokenizer)([example])
    mask = batch.pop("completion_mask")[:, 1:].to(loaded.device)
    inputs = {k: v.to(loaded.device) for k, v in batch.items()}
    with torch.inference_mode():
        logits = loaded.model(**inputs).logits[:, :-1].float()
    logps = torch.log_softmax(logits, dim=-1).gather(2, inputs["input_ids"][:, 1:, None])[..., 0]
    sums = (logps * mask).sum(dim=1)
    return [(float(sums[i]), int(mask[i].sum())) for i in range(2)]


def _gaps(loaded: LoadedModel, rows: list[dict[str, Any]]) -> list[tuple[float, float]]:
    """Each row's (summed, per-token) log-prob gap chosen - rejected, from one pair of forwards."""
    gaps = []
    for row in rows:
        if vision.is_vision_row(row):
            (c, nc), (r, nr) = vision_logps(loaded, row)
        else:
            (c, nc), (r, nr) = completion_logps(loaded, row["prompt"],
                                                [row["chosen"], row["rejected"]])
        gaps.append((c - r, c / nc - r / nr))
    return gaps


def _load(model_path: str | Path | None, adapter: Path | None, device: str) -> LoadedModel:
    """The model (a causal LM, or a vision-language model with its processor) for scoring."""
    try:
        if model_path is not None and vision.is_vision_model(resolve_model_path(model_path)):
            from mctsep.policy.backends.vlm.loading import load_vlm

            return load_vlm(model_path, adapter, device=device, dtype="auto")
        return load_model(model_path, adapter, device=device, dtype="auto")
    except PolicyError as exc:
        raise TrainError(str(exc)) from exc


def reference_gaps(
    model_path: str | Path | None,
    reference_adapter: Path | None,
    rows: Sequence[dict[str, Any]],
    *,
    device: str = "auto",
) -> list[float]:
    """Each row's summed log-prob gap under base+``reference_adapter``: a margin's reference
    side, computed once where several adapters are measured against the same reference."""
    return [g for g, _ in _gaps(_load(model_path, reference_adapter, device),
                                clean_dpo_rows(rows))]


def preference_metrics(
    model_path: str | Path | None,
    adapter: Path | None,
    rows: Sequence[dict[str, Any]],
    reference_adapter: Path | None = None,
    *,
    device: str = "auto",
    reference: Sequence[float] | None = None,
) -> PreferenceMetrics:
    """Accuracy, log-prob gap and DPO margin of base+``adapter`` on DPO rows.

    The reference is base+``reference_adapter`` (None: the base model itself), i.e. the pi_ref
    of the DPO stage: None for ``reference="base"``, the SFT adapter for "start"/"start_copy";
    ``reference``: its gaps already computed (``reference_gaps``), so it is not run again;
    a ``reference_adapter`` equal to ``adapter`` (DPO's "start" reference before training) is the
    same weights, so its gaps are the policy's own and the margin is 0 with no second pass.
    Gap and margin are summed log-probs (what DPO sees); ``normalized_accuracy`` ranks by
    per-token log-probs (what the policy acts on).
    """
    clean = clean_dpo_rows(rows)
    policy = _load(model_path, adapter, device)
    both = _gaps(policy, clean)
    del policy
    gaps = [g for g, _ in both]
    if reference is None and reference_adapter == adapter:
        reference = gaps
    if reference is None:
        reference = reference_gaps(model_path, reference_adapter, clean, device=device)
    if len(reference) != len(gaps):
        raise TrainError(f"{len(reference)} reference gaps for {len(gaps)} rows: compute them "
                         "on the same rows")
    margins = [g - r for g, r in zip(gaps, reference, strict=True)]
    n = len(clean)
    return PreferenceMetrics(
        rows=n,
        accuracy=sum(g > 0 for g in gaps) / n,
        gap=sum(gaps) / n,
        margin=sum(margins) / n,
        margin_accuracy=sum(m > 0 for m in margins) / n,
        normalized_accuracy=sum(g > 0 for _, g in both) / n,
        row_gaps=tuple(gaps),
    )


def flips(before: Sequence[float], after: Sequence[float]) -> dict[str, int]:
    """Rows whose ranking a training stage changed: with few rows, an accuracy delta of a
    row or two is noise, and these counts (a paired sign test's inputs) show it."""
    pairs = list(zip(before, after, strict=True))
    return {
        "to_right": sum(b <= 0 < a for b, a in pairs),
        "to_wrong": sum(a <= 0 < b for b, a in pairs),
    }


def preference_record(
    before: dict[str, Any] | None, after: dict[str, Any] | None, rows: int, train_rows: int,
    reference: str = "base",
) -> dict[str, Any]:
    """An iteration's preference.json: held-out metrics before and after DPO (``asdict`` of
    PreferenceMetrics, None without held-out rows), the rows whose ranking flipped, and which
    pi_ref the margins are measured against (``TrainConfig.reference``: DPO's own)."""
    changed = flips(before["row_gaps"], after["row_gaps"]) if before and after else None
    return {
        "before": before,
        "after": after,
        "flips": changed,
        "rows": rows,
        "train_rows": train_rows,
        "margin_reference": reference,
    }


def preference_accuracy(
    model_path: str | Path | None,
    adapter: Path | None,
    rows: Sequence[dict[str, Any]],
    *,
    device: str = "auto",
    length_normalized: bool = False,
) -> float:
    """Fraction of DPO rows where base+``adapter`` gives the chosen reply the higher log-prob."""
    clean = clean_dpo_rows(rows)
    gaps = _gaps(_load(model_path, adapter, device), clean)
    return sum((norm if length_normalized else total) > 0 for total, norm in gaps) / len(gaps)
