"""Scoring candidate continuations on top of a prefilled prompt: the pieces every transformers
backend shares (``HFPolicy``, and ``backends.vlm``, whose prompts also hold images).

pi_theta(a|s) is the softmax over candidates of each continuation's summed (or mean) token
log-probability. The first token of every continuation is read off the prompt's last logits;
the rest are fed in ONE forward on top of the prompt's KV cache, packed into a single row as a
token trie under a tree-attention mask (``batched.candidate_trie``), each trie node at the
position it would have right after the prompt. That position is the prompt's length for a text
model, and less for a model with multimodal rotary positions (Qwen2-VL: an image of N tokens
advances the position by its grid's side only), so callers pass it (``start``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch
from transformers import DynamicCache, PreTrainedModel

from mctsep.policy.backends.hf.batched import candidate_trie, trie_rest
from mctsep.policy.backends.hf.cache import fork


def softmax(scores: Sequence[float]) -> list[float]:
    top = max(scores)
    weights = [math.exp(s - top) for s in scores]
    total = sum(weights)
    return [w / total for w in weights]


def action_scores(found: Sequence[tuple[float, int]], action_score: str) -> list[float]:
    """Each candidate's score from its (summed log-probability, token count): 'sum' or 'mean'."""
    if action_score == "sum":
        return [total for total, _ in found]
    return [total / length for total, length in found]


def summed_logprobs(
    last_logits: torch.Tensor,
    continuations: Sequence[Sequence[int]],
    rest: Callable[[], list[float]],
) -> list[float]:
    """Summed log-probabilities of ``continuations``: the first token from the prompt's last
    logits, the others from ``rest()`` (called only when some continuation has more than one
    token; it returns each one's sum after its first token)."""
    first_lp = last_logits.log_softmax(-1)
    firsts = [float(first_lp[c[0]]) for c in continuations]
    if max(len(c) for c in continuations) == 1:
        return firsts
    return [f + r for f, r in zip(firsts, rest(), strict=True)]


def logprobs_in_chunks(
    continuations: Sequence[list[int]],
    size: int,
    score: Callable[[list[list[int]]], list[float]],
) -> list[tuple[float, int]]:
    """(summed log-probability, token count) of each continuation, ``size`` per forward."""
    found: list[tuple[float, int]] = []
    for start in range(0, len(continuations), size):
        chunk = list(continuations[start : start + size])
        found += [(t, len(c)) for t, c in zip(score(chunk), chunk, strict=True)]
    return found


def packed_rest(
    model: PreTrainedModel,
    kv: DynamicCache,
    continuations: list[list[int]],
    *,
    share: bool,
    start: int,
    device: torch.device,
) -> tuple[list[float], int]:
    """Each continuation's summed log-probability after its first token, and the number of
    trie tokens fed: the candidates' trie in ONE row on top of ``kv`` (not modified).

    A prefix that several candidates share is fed once (``share``; off: each candidate has its
    own copy). Each position sees the whole prompt and its own ancestors in the trie (a 4D
    additive mask, which transformers passes to eager/sdpa attention as is) and gets position
    ``start + depth``, so every candidate's log-probabilities are those of feeding it alone.
    """
    prompt_len = kv.get_seq_length()
    trie = candidate_trie(continuations, share)
    total = len(trie.inputs)
    allowed = torch.ones((total, prompt_len + total), dtype=torch.bool)
    allowed[:, prompt_len:] = trie.ancestry()
    dtype = model.dtype
    mask = torch.zeros((1, 1, total, prompt_len + total), dtype=dtype)
    mask.masked_fill_(~allowed, torch.finfo(dtype).min)
    with torch.inference_mode():
        logits = model(
            input_ids=torch.tensor([trie.inputs], device=device),
            attention_mask=mask.to(device),
            position_ids=(start + torch.tensor(trie.depth)).unsqueeze(0).to(device),
            past_key_values=fork(kv),
            use_cache=True,
        ).logits[0]
    return trie_rest(logits, trie, len(continuations)), total


def first_token_ids(tokenizer, words: Sequence[str], device: torch.device) -> torch.Tensor:
    """The first token of each word (its case variants: "yes", "Yes"), deduplicated."""
    ids = sorted({tokenizer.encode(w, add_special_tokens=False)[0] for w in words})
    return torch.tensor(ids, device=device)


def yes_share(logits: torch.Tensor, yes_ids: torch.Tensor, no_ids: torch.Tensor) -> float:
    """sigmoid(log P(yes) - log P(no)) of one position's logits, each side summed over its
    case variants: the self-critic's answer."""
    log_probs = logits.float().log_softmax(-1)
    yes = torch.logsumexp(log_probs[yes_ids], 0)
    no = torch.logsumexp(log_probs[no_ids], 0)
    return float(torch.sigmoid(yes - no))
