"""A LoRA adapter that stacks another one, stored as the rank it adds.

Why: DPO with ``train.reference: start`` trains a fresh LoRA on the merged incoming adapter and
concatenates the two (``train.dpo.concat_adapters``, PEFT's ``combination_type="cat"``): rank
r1 + r2, whose first r1 rank rows are the incoming adapter's own weights (its lora_A times its
scaling, its lora_B as it is). Stored whole, a DPO adapter costs twice an SFT one (19.6 MB
against 9.8 MB for SmolLM2 at rank 16), though the archive already holds the incoming half; the
reference run's folder has a 150 MB limit. The archive (``mctsep.archive``) stores such an
adapter as its last r2 rank rows (the "tail") plus the name of the adapter it stacks, and joins
the two when unpacking. It does so only where the join reproduces the stored file byte for byte
(checked when packing), so nothing is ever restored approximately; any other adapter is stored
whole.

PEFT writes no record of a concatenation (its saved config is an ordinary rank-(r1+r2) LoRA),
so the stacked adapter is found by content: same tensor names, a smaller rank, and an exact
prefix. That is written here by hand: PEFT has no "subtract an adapter" or split operation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import torch

# rank axis of each LoRA tensor: lora_A is [r, in] (conv: [r, in, k, k]), lora_B is [out, r]
RANK_AXIS = {"lora_A": 0, "lora_embedding_A": 0, "lora_B": 1, "lora_embedding_B": 1}
SCALED = ("lora_A", "lora_embedding_A")  # PEFT's cat scales the A half by weight x scaling


def _part(name: str) -> str | None:
    """Which LoRA tensor ``name`` is ("lora_A", ...), or None for anything else."""
    for part in name.split("."):
        if part in RANK_AXIS:
            return part
    return None


def scale_of(config: Mapping[str, Any]) -> float | None:
    """The scaling PEFT applies to an adapter with this ``adapter_config.json`` (alpha / r, or
    alpha / sqrt(r) with rsLoRA); None where modules may differ (rank or alpha patterns)."""
    if config.get("rank_pattern") or config.get("alpha_pattern"):
        return None
    try:
        rank, alpha = int(config["r"]), float(config["lora_alpha"])
    except (KeyError, TypeError, ValueError):
        return None
    if rank <= 0:
        return None
    return alpha / (math.sqrt(rank) if config.get("use_rslora") else rank)


def _rank(tensors: Mapping[str, torch.Tensor]) -> int | None:
    """The one rank of an adapter's LoRA tensors; None if any tensor is not a LoRA one or the
    ranks differ."""
    ranks = set()
    for name, tensor in tensors.items():
        part = _part(name)
        if part is None or not tensor.is_floating_point():
            return None
        ranks.add(tensor.shape[RANK_AXIS[part]])
    return ranks.pop() if len(ranks) == 1 else None


def join(first: Mapping[str, torch.Tensor], tail: Mapping[str, torch.Tensor],
         scale: float) -> dict[str, torch.Tensor]:
    """The stacked adapter again: ``first``'s tensors (A times ``scale``, computed in float32 as
    PEFT does, then in the tail's dtype) followed along the rank axis by ``tail``'s."""
    joined = {}
    for name, rest in tail.items():
        part = _part(name)
        if part is None or name not in first:
            raise ValueError(f"tensor {name} is not a LoRA tensor of the stacked adapter")
        head = first[name].float() * scale if part in SCALED else first[name].float()
        joined[name] = torch.cat([head.to(rest.dtype), rest], dim=RANK_AXIS[part]).contiguous()
    return joined


def split(whole: Mapping[str, torch.Tensor], first: Mapping[str, torch.Tensor],
          scale: float) -> dict[str, torch.Tensor] | None:
    """``whole``'s tail past ``first``'s rank where ``whole`` stacks ``first`` exactly (same
    names, ``first``'s rank rows equal to ``join`` of it); else None."""
    if set(whole) != set(first):
        return None
    ranks = _rank(whole), _rank(first)
    if ranks[0] is None or ranks[1] is None or ranks[1] >= ranks[0]:
        return None
    r1 = ranks[1]
    tail = {}
    for name, tensor in whole.items():
        axis = RANK_AXIS[_part(name)]  # type: ignore[index]  # _rank checked every name
        if tensor.shape[:axis] + tensor.shape[axis + 1:] != \
                first[name].shape[:axis] + first[name].shape[axis + 1:]:
            return None
        tail[name] = tensor.narrow(axis, r1, tensor.shape[axis] - r1).contiguous()
    rebuilt = join(first, tail, scale)
    if any(not torch.equal(rebuilt[name], whole[name]) for name in whole):
        return None
    return tail
