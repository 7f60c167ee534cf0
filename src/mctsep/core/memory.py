"""Giving a finished training stage's memory back to the operating system.

Why: a process that trained keeps its peak resident size after the trainer, model and data
are gone. Python frees them, but glibc keeps the freed pages in its heaps for reuse, so the
process still holds them; measured on SmolLM2-135M SFT (benchmarks/train_memory.py): 3.1 GB
resident after training, 2.5 GB after ``gc.collect()``, 0.6 GB after ``malloc_trim(0)``. On the
reference run a process that had trained held 13 GB while Ray's evaluation workers beside it
needed theirs, and Ray's memory monitor killed a worker. No library wraps malloc_trim, so it is
called through ctypes here.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
from functools import cache


def resident_gb() -> float | None:
    """This process's resident set size in GB (None where /proc is absent)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1e6
    except OSError:
        return None
    return None


@cache
def _malloc_trim() -> ctypes._CFuncPtr | None:  # type: ignore[name-defined]
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        return libc.malloc_trim
    except (OSError, AttributeError):  # not glibc (musl, macOS): nothing to trim
        return None


def release_memory() -> bool:
    """Collect garbage, then ask glibc to return its free heap pages; False where the C
    library has no malloc_trim (the collection still ran)."""
    gc.collect()
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True
