"""DPO's chosen and rejected rows share their prompt: run it through the model once, not twice.

TRL's DPOTrainer forwards a batch of pairs as ``[chosen rows; rejected rows]``, each a full
prompt + completion, right-padded. Our prompts are whole trajectories so far (~3,000 tokens on
WebShop) and completions one action (~10 tokens), so nearly all of the reference pass and of
every training step is the same prompt run twice. A causal model's hidden states before the first
token where two rows differ depend only on the tokens before it, so this wrapper of the model's
backbone runs each pair's common prefix once, repeats its K/V cache for the two rows and runs only
their suffixes. Gradients flow through the cache into the shared prefix, so log-probs, loss and
gradients are the plain forward's up to float rounding (tests/train/test_shared_prompt.py);
benchmarks/dpo_speed.py measured the reference pass 2.2x and a whole stage 1.44x faster.

Written by hand: TRL 1.16 has no prefix sharing (its padding-free mode is disabled), and it calls
the backbone from its fused LM head (``trl.trainer.utils.add_fused_lm_head``), so wrapping the
backbone leaves every other part of TRL's loss as it is. A batch this cannot share (odd size,
other inputs than ids and mask, gradient checkpointing, rows without a common prefix) runs the
plain forward.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import torch
from torch import nn
from transformers.modeling_outputs import BaseModelOutputWithPast

_SHAREABLE = {"input_ids", "attention_mask", "use_cache"}
# what PEFT's forward passes besides, at values that ask for nothing but the hidden states
_PLAIN_VALUES: dict[str, tuple[Any, ...]] = {
    "inputs_embeds": (None,), "output_attentions": (None, False),
    "output_hidden_states": (None, False), "return_dict": (None, True)}


@contextmanager
def shared_prompt_forward(backbone: nn.Module) -> Iterator[None]:
    """Within the block, ``backbone`` runs the common prefix of each pair (rows i and i + n/2)
    once. The module's own forward is back afterwards."""
    plain = backbone.forward
    patched_before = "forward" in vars(backbone)

    def forward(*args: Any, **kwargs: Any) -> Any:
        shared = None if args else _pairs_forward(backbone, plain, kwargs)
        return plain(*args, **kwargs) if shared is None else shared

    backbone.forward = forward  # type: ignore[method-assign]
    try:
        yield
    finally:
        if patched_before:
            backbone.forward = plain  # type: ignore[method-assign]
        else:
            del backbone.forward  # the class's forward again


@contextmanager
def labels_only_lm_head() -> Iterator[None]:
    """Within the block, TRL's fused LM head projects only the positions that carry a label on
    a CPU too. Off Triton devices it scores every position, so that an XLA compiler sees one
    tile shape per batch; a CPU compiles nothing, and a DPO row of ~3,000 tokens has ~10 label
    positions, so the vocabulary projection of all the others (a third of a pair's forward on
    SmolLM2, vocabulary 49,152) is waste. Positions without a label are zero either way. Wraps
    TRL's private ``_use_triton`` (TRL is pinned; a TRL without it is left as it is)."""
    import trl.trainer.utils as trl_utils

    original = getattr(trl_utils, "_use_triton", None)
    if original is None:
        yield
        return
    trl_utils._use_triton = lambda device: original(device) or device.type == "cpu"
    try:
        yield
    finally:
        trl_utils._use_triton = original


def common_prefix(ids: torch.Tensor, mask: torch.Tensor, a: int, b: int) -> int:
    """How many leading tokens rows ``a`` and ``b`` share, both attended (right padding)."""
    same = (ids[a] == ids[b]) & (mask[a] == 1) & (mask[b] == 1)
    return int(same.long().cumprod(0).sum())


def _pairs_forward(
    backbone: nn.Module, plain: Callable[..., Any], kwargs: dict[str, Any]
) -> BaseModelOutputWithPast | None:
    """The backbone's last hidden states with each pair's prefix run once; None: not shareable."""
    ids, mask = kwargs.get("input_ids"), kwargs.get("attention_mask")
    for key, value in kwargs.items():
        if key not in _SHAREABLE and not any(value is v for v in _PLAIN_VALUES.get(key, ())):
            return None  # asked for more than hidden states: run as it is
    if ids is None or mask is None or ids.dim() != 2:
        return None
    if ids.size(0) % 2 or getattr(backbone, "gradient_checkpointing", False):
        return None  # not pairs; or a checkpointed backbone, which builds no cache
    n, length = ids.size(0) // 2, ids.size(1)
    rows: list[torch.Tensor | None] = [None] * ids.size(0)
    for a in range(n):
        pair = [a, a + n]
        # the pair's own width: the batch's padding beyond it is left out (its positions carry
        # no label, so zeros stand there), and the suffix pass needs one token at least
        width = int(mask[pair].sum(dim=1).max())
        c = min(common_prefix(ids, mask, a, a + n), width - 1)
        if c < 1:
            hidden = plain(input_ids=ids[pair, :width], attention_mask=mask[pair, :width],
                           use_cache=False).last_hidden_state
        else:
            prefix = plain(input_ids=ids[a:a + 1, :c], attention_mask=mask[a:a + 1, :c],
                           use_cache=True)
            cache = prefix.past_key_values
            cache.batch_repeat_interleave(2)
            suffix = plain(input_ids=ids[pair, c:width], attention_mask=mask[pair, :width],
                           past_key_values=cache, use_cache=True)
            hidden = torch.cat([prefix.last_hidden_state.expand(2, -1, -1),
                                suffix.last_hidden_state], dim=1)
        hidden = nn.functional.pad(hidden, (0, 0, 0, length - width))
        rows[a], rows[a + n] = hidden[0], hidden[1]
    return BaseModelOutputWithPast(last_hidden_state=torch.stack(rows))  # type: ignore[arg-type]
