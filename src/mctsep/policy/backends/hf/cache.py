"""A bounded LRU of prefilled prompt prefixes (transformers ``DynamicCache`` + last logits).

Why: MCTS asks for priors of states that extend each other (a trajectory) or share a parent (a
tree). Each entry maps a token sequence to its KV cache, so a new prompt only prefills what no
cached entry covers. Lookup takes the entry with the longest COMMON prefix with the new prompt
(not only entries that are whole prefixes of it), and crops a fork of it to that length: a
sibling, the parent's prompt with its candidate list, or a history-windowed prompt that changed
after the first observation all still reuse what they share.

Sharing tensors instead of copying them: ``DynamicLayer.update`` concatenates into NEW tensors
and ``crop``/``batch_repeat_interleave`` rebind the layer's attributes, never write into the old
tensors. So a fork only needs new layer objects pointing at the same tensors (``fork`` below),
and an entry for a shorter checkpoint of the same forward (a state's prefix inside its full
prompt) is a cropped view that costs no memory. Memory is counted per underlying storage, so
views are not double counted and the ``max_mb`` bound is real.

Only full-attention ``DynamicLayer`` caches can be cropped and extended like this;
:func:`supports_prefix_reuse` tells the policy to fall back to fresh prefills for other models
(sliding-window or linear-attention layers).

:func:`prefill` is the one way a backend runs a prompt through this cache: it takes a KEY (the
prompt's token ids; a prompt with images puts each image's digest in place of its first token,
since the same placeholder tokens stand for any image) and a callback that feeds the uncached
rest to the model (which knows the prompt's images and positions).
"""

from __future__ import annotations

import copy
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from transformers import DynamicCache, PretrainedConfig
from transformers.cache_utils import DynamicLayer

from mctsep.policy.base import PolicyStats

# run(start, kv, keep): feed the prompt's tokens from ``start`` on top of ``kv`` (extending it in
# place) and return the float32 logits at the positions ``keep`` (relative to ``start``).
Run = Callable[[int, DynamicCache, torch.Tensor], torch.Tensor]


def supports_prefix_reuse(config: PretrainedConfig) -> bool:
    """True when every layer of the model's DynamicCache is a plain full-attention layer."""
    probe = DynamicCache(config=config)
    return bool(probe.layers) and all(type(layer) is DynamicLayer for layer in probe.layers)


def fork(cache: DynamicCache) -> DynamicCache:
    """A cache that can be extended, cropped or batch-expanded without touching ``cache``.

    Hand-written because transformers only offers ``copy.deepcopy`` (a full copy of every K/V
    tensor, which the next forward's ``torch.cat`` would copy again). The shallow copy is safe for
    ``DynamicLayer`` for the reason given in the module docstring.
    """
    clone = copy.copy(cache)
    clone.layers = [copy.copy(layer) for layer in cache.layers]
    return clone


def _storages(cache: DynamicCache) -> list[tuple[int, int]]:
    """(data pointer, bytes) of every storage the cache's tensors live in."""
    out = []
    for layer in cache.layers:
        for tensor in (layer.keys, layer.values):
            if isinstance(tensor, torch.Tensor) and tensor.numel():
                storage = tensor.untyped_storage()
                out.append((storage.data_ptr(), storage.nbytes()))
    return out


@dataclass
class Entry:
    tokens: np.ndarray  # int64 token ids the cache covers
    kv: DynamicCache  # batch 1
    last_logits: torch.Tensor  # [vocab] logits after the last token, float32
    storages: list[tuple[int, int]] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.tokens.shape[0])


@dataclass(frozen=True)
class Match:
    entry: Entry | None
    length: int  # tokens of the query the entry covers (0 when entry is None)


class PrefixCache:
    """LRU over at most ``max_entries`` entries and, optionally, ``max_mb`` megabytes."""

    def __init__(self, max_entries: int, max_mb: float | None = None) -> None:
        if max_entries < 1:
            raise ValueError("max_entries must be >= 1")
        self.max_entries = max_entries
        self.max_bytes = None if max_mb is None else int(max_mb * 2**20)
        self._entries: OrderedDict[tuple[int, ...], Entry] = OrderedDict()
        self._refs: dict[int, list[int]] = {}  # storage pointer -> [bytes, number of entries]
        self.bytes = 0
        self.evictions = 0

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, tokens: Sequence[int]) -> bool:
        return tuple(tokens) in self._entries

    def clear(self) -> None:
        self._entries.clear()
        self._refs.clear()
        self.bytes = 0

    def lookup(self, tokens: Sequence[int]) -> Match:
        """The entry sharing the longest common prefix with ``tokens`` (marked recently used)."""
        key = tuple(tokens)
        exact = self._entries.get(key)
        if exact is not None:
            self._entries.move_to_end(key)
            return Match(exact, len(key))
        query = np.asarray(tokens, dtype=np.int64)
        best_key, best_len = None, 0
        for entry_key, entry in self._entries.items():
            n = min(len(entry), len(query))
            if n <= best_len:
                continue
            differ = np.flatnonzero(entry.tokens[:n] != query[:n])
            common = int(differ[0]) if differ.size else n
            if common > best_len:
                best_key, best_len = entry_key, common
        if best_key is None:
            return Match(None, 0)
        self._entries.move_to_end(best_key)
        return Match(self._entries[best_key], best_len)

    def put(self, tokens: Sequence[int], kv: DynamicCache, last_logits: torch.Tensor) -> None:
        """Store ``kv`` (not copied: callers hand over a cache they no longer extend)."""
        key = tuple(tokens)
        if key in self._entries:
            self._entries.move_to_end(key)
            return
        entry = Entry(np.asarray(key, dtype=np.int64), kv, last_logits, _storages(kv))
        new_bytes = sum(b for ptr, b in dict(entry.storages).items() if ptr not in self._refs)
        if self.max_bytes is not None and new_bytes > self.max_bytes:
            return  # larger than the whole budget: caching it would evict everything for nothing
        self._entries[key] = entry
        for ptr, nbytes in dict(entry.storages).items():
            ref = self._refs.setdefault(ptr, [nbytes, 0])
            if ref[1] == 0:
                self.bytes += nbytes
            ref[1] += 1
        while len(self._entries) > self.max_entries or (
            self.max_bytes is not None and self.bytes > self.max_bytes and len(self._entries) > 1
        ):
            self._evict_oldest()

    def _evict_oldest(self) -> None:
        _, entry = self._entries.popitem(last=False)
        self.evictions += 1
        for ptr in dict(entry.storages):
            ref = self._refs[ptr]
            ref[1] -= 1
            if ref[1] == 0:
                self.bytes -= ref[0]
                del self._refs[ptr]


def prefill(
    cache: PrefixCache | None,
    key: Sequence[int],
    run: Run,
    *,
    stats: PolicyStats,
    config: PretrainedConfig,
    device: torch.device,
    checkpoints: Iterable[int] = (),
    snap: Callable[[int], int] | None = None,
) -> tuple[DynamicCache, torch.Tensor]:
    """KV cache and last-position logits for the prompt ``key`` names, prefilling only what
    ``cache`` (None: no reuse) does not hold.

    The returned cache belongs to the prefix cache: fork it before extending it. Every
    ``checkpoint`` (a length, e.g. the state's prefix inside a prompt with candidates) gets an
    entry of its own, a cropped view of the same tensors. ``snap(start)`` may move the reuse
    point back (never forward), e.g. out of an image, which cannot be fed in part.
    """
    n = len(key)
    match = cache.lookup(key) if cache is not None else None
    if match is not None and match.entry is not None and match.length == n == len(match.entry):
        stats.cache_hits += 1
        stats.tokens_reused += n
        return match.entry.kv, match.entry.last_logits
    start = 0
    if match is not None and match.entry is not None and match.length > 0:
        start = min(match.length, n - 1)  # at least one new token yields the last logits
        if snap is not None:
            start = snap(start)
    if start > 0:
        assert match is not None and match.entry is not None
        kv = fork(match.entry.kv)
        kv.crop(start - len(match.entry))  # transformers 5: a negative count to remove
        stats.cache_hits += 1
    else:
        kv = DynamicCache(config=config)
        stats.cache_misses += 1
    marks = sorted({c for c in checkpoints if start < c < n} | {n})
    keep = torch.tensor([m - 1 - start for m in marks], device=device)
    with torch.inference_mode():
        logits = run(start, kv, keep)
    stats.forwards += 1
    stats.tokens_prefilled += n - start
    stats.tokens_reused += start
    if cache is not None:
        for i, mark in enumerate(marks[:-1]):
            view = fork(kv)
            view.crop(mark - n)
            cache.put(key[:mark], view, logits[i])
        cache.put(key, kv, logits[-1])
    return kv, logits[-1]
