"""What the CPU can do fast, read once from the hardware, for dtype choice and benchmark headers.

bfloat16 on a CPU is only fast where the matmuls run in bf16 kernels (AMX-BF16 or AVX512-BF16):
issue #17 measured the same prior call 2.4x faster than float32 on an AMX CPU and 4.6x slower on
an AVX2-only one, so ``dtype: auto`` follows these flags rather than a fixed choice. torch exposes
only its vector ISA level (``torch.backends.cpu.get_cpu_capability``: "AVX2", "AVX512"), not the
bf16 extensions, hence the flags are read from /proc/cpuinfo (Linux; elsewhere none are known and
float32 is chosen).
"""

from __future__ import annotations

import os
import platform
from functools import cache
from pathlib import Path

BF16_FLAGS = ("amx_bf16", "avx512_bf16")
CPUINFO = Path("/proc/cpuinfo")


@cache
def _cpuinfo() -> dict[str, str]:
    """The first processor's fields of /proc/cpuinfo (empty where there is none)."""
    try:
        text = CPUINFO.read_text(errors="replace")
    except OSError:
        return {}
    fields: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            break
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    return fields


def cpu_flags() -> frozenset[str]:
    return frozenset(_cpuinfo().get("flags", "").split())


def cpu_model() -> str:
    return _cpuinfo().get("model name") or platform.processor() or platform.machine() or "unknown"


def bf16_kernels(flags: frozenset[str] | None = None) -> list[str]:
    """Which of the bf16 matmul extensions the CPU has (``flags``: as read, unless given)."""
    flags = cpu_flags() if flags is None else flags
    return [flag for flag in BF16_FLAGS if flag in flags]


# "0" or "1" overrides what the CPU's flags say (flags passed explicitly still count): "0" times
# the float32 path a CPU without bf16 kernels takes, on one that has them; the test suite sets
# "0" so that its processes (Ray workers and CLI subprocesses included) compare within float32
# tolerances on every machine.
OVERRIDE = "MCTSEP_CPU_BF16"


def cpu_has_fast_bf16(flags: frozenset[str] | None = None) -> bool:
    if flags is None and (forced := os.environ.get(OVERRIDE)) in ("0", "1"):
        return forced == "1"
    return bool(bf16_kernels(flags))


def describe() -> str:
    """One line for a benchmark's header: model, cores, and the bf16 flags found."""
    found = bf16_kernels()
    kernels = ", ".join(found) if found else f"none ({' / '.join(BF16_FLAGS)} absent)"
    return f"CPU: {cpu_model()}, {os.cpu_count()} cores; bf16 matmul kernels: {kernels}"
