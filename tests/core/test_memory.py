"""Returning freed heap pages to the operating system (core/memory.py)."""

from __future__ import annotations

import pytest

from mctsep.core.memory import _malloc_trim, release_memory, resident_gb


@pytest.mark.skipif(_malloc_trim() is None or resident_gb() is None,
                    reason="needs glibc's malloc_trim and /proc")
def test_freed_but_fragmented_heap_pages_are_given_back() -> None:
    # 2 KB blocks come from malloc (above Python's small-object allocator); keeping every
    # 64th alive pins the heap, so glibc cannot shrink it from the top on its own
    blocks = [bytearray(2048) for _ in range(150_000)]
    pinned = blocks[::64]
    del blocks
    held = resident_gb()
    assert release_memory()
    after = resident_gb()
    assert held is not None and after is not None
    assert held - after > 0.1, f"{held:.3f} GB before, {after:.3f} GB after"
    assert len(pinned) == 2344  # the pinned blocks are still there and intact
    assert all(len(b) == 2048 for b in pinned)
