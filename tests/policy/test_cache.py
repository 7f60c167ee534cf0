"""PrefixCache and fork on real DynamicCaches from the tiny Llama."""

from __future__ import annotations

import torch
from transformers import DynamicCache

from mctsep.policy.backends.hf.cache import PrefixCache, fork, supports_prefix_reuse


def prefill(model, ids: list[int], kv: DynamicCache | None = None):
    kv = kv if kv is not None else DynamicCache(config=model.config)
    with torch.no_grad():
        out = model(torch.tensor([ids]), past_key_values=kv, use_cache=True)
    return kv, out.logits[0, -1]


def test_tiny_llama_supports_prefix_reuse(tiny_model):
    assert supports_prefix_reuse(tiny_model.config)


def test_fork_can_be_extended_cropped_and_expanded_without_touching_the_original(tiny_model):
    kv, _ = prefill(tiny_model, list(range(3, 20)))
    keys = [layer.keys.clone() for layer in kv.layers]
    child = fork(kv)
    prefill(tiny_model, [5, 6, 7], child)
    assert child.get_seq_length() == 20
    cropped = fork(kv)
    cropped.crop(-5)
    assert cropped.get_seq_length() == 12
    wide = fork(kv)
    wide.batch_repeat_interleave(4)
    assert wide.layers[0].keys.shape[0] == 4
    assert kv.get_seq_length() == 17
    assert all(torch.equal(a, layer.keys) for a, layer in zip(keys, kv.layers, strict=True))


def test_cropped_fork_continues_exactly_like_a_fresh_prefill(tiny_model):
    ids = list(range(3, 30))
    kv, _ = prefill(tiny_model, ids)
    shorter = fork(kv)
    shorter.crop(-10)
    _, via_crop = prefill(tiny_model, [40, 41], shorter)
    _, fresh = prefill(tiny_model, ids[:-10] + [40, 41])
    assert torch.allclose(via_crop, fresh, atol=1e-5)


def test_lookup_finds_the_longest_common_prefix(tiny_model):
    cache = PrefixCache(max_entries=8)
    for ids in ([1, 2, 3], [1, 2, 3, 4, 5], [1, 9]):
        kv, logits = prefill(tiny_model, ids)
        cache.put(ids, kv, logits)
    assert cache.lookup([1, 2, 3, 4, 5]).length == 5
    match = cache.lookup([1, 2, 3, 4, 7, 8])
    assert match.length == 4 and len(match.entry) == 5
    assert cache.lookup([1, 9, 9]).length == 2
    assert cache.lookup([7]).entry is None


def test_lru_evicts_least_recently_used_entries(tiny_model):
    cache = PrefixCache(max_entries=2)
    for ids in ([1, 2], [3, 4], [5, 6]):
        cache.put(ids, *prefill(tiny_model, ids))
        cache.lookup([1, 2])  # keep [1, 2] fresh
    assert [1, 2] in cache and [5, 6] in cache and [3, 4] not in cache
    assert cache.evictions == 1


def test_memory_bound_counts_shared_storage_once(tiny_model):
    ids = list(range(3, 43))
    kv, logits = prefill(tiny_model, ids)
    per_entry = sum(
        t.untyped_storage().nbytes() for layer in kv.layers for t in (layer.keys, layer.values)
    )
    cache = PrefixCache(max_entries=10, max_mb=2.5 * per_entry / 2**20)
    view = fork(kv)
    view.crop(-20)
    cache.put(ids[:20], view, logits)
    cache.put(ids, kv, logits)
    assert len(cache) == 2 and cache.bytes == per_entry  # the view shares the full storage
    for start in (50, 100, 150):
        other = list(range(start, start + 40))
        cache.put(other, *prefill(tiny_model, other))
    assert cache.bytes <= 2.5 * per_entry
    assert len(cache) == 2
    cache.clear()
    assert cache.bytes == 0 and len(cache) == 0
