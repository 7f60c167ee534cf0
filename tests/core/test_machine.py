"""core.machine: the bf16 kernels are read from the CPU flags, and dtype 'auto' follows them."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from mctsep.core import machine
from mctsep.policy.backends.hf import loading

CPUINFO = """processor\t: 0
vendor_id\t: GenuineIntel
model name\t: Intel(R) Xeon(R) Platinum 8480+
flags\t\t: fpu sse2 avx2 avx512f amx_tile amx_bf16

processor\t: 1
model name\t: Intel(R) Xeon(R) Platinum 8480+
flags\t\t: fpu
"""


@pytest.fixture
def cpuinfo(tmp_path: Path, monkeypatch):
    def use(text: str) -> None:
        path = tmp_path / "cpuinfo"
        path.write_text(text)
        monkeypatch.setattr(machine, "CPUINFO", path)
        machine._cpuinfo.cache_clear()

    yield use
    machine._cpuinfo.cache_clear()


def test_first_processor_flags_and_model_are_read(cpuinfo):
    cpuinfo(CPUINFO)
    assert "amx_bf16" in machine.cpu_flags() and "fpu" in machine.cpu_flags()
    assert machine.cpu_model() == "Intel(R) Xeon(R) Platinum 8480+"
    assert machine.bf16_kernels() == ["amx_bf16"]
    assert "amx_bf16" in machine.describe() and "Platinum 8480+" in machine.describe()


def test_avx2_only_cpu_has_no_bf16_kernels(cpuinfo):
    cpuinfo(CPUINFO.replace(" avx512f amx_tile amx_bf16", ""))
    assert machine.bf16_kernels() == [] and not machine.cpu_has_fast_bf16()
    assert "none" in machine.describe()
    assert machine.cpu_has_fast_bf16(frozenset({"avx512_bf16"}))


def test_no_cpuinfo_means_no_flags(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(machine, "CPUINFO", tmp_path / "absent")
    machine._cpuinfo.cache_clear()
    try:
        assert machine.cpu_flags() == frozenset() and not machine.cpu_has_fast_bf16()
        assert machine.cpu_model()  # platform's answer, never empty
    finally:
        machine._cpuinfo.cache_clear()


@pytest.mark.parametrize("fast", [True, False])
def test_auto_dtype_follows_the_kernels_for_inference_only(monkeypatch, fast: bool):
    monkeypatch.setattr(machine, "cpu_has_fast_bf16", lambda flags=None: fast)
    cpu = torch.device("cpu")
    assert loading.resolve_dtype("auto", cpu) == (torch.bfloat16 if fast else torch.float32)
    assert loading.resolve_dtype("auto", cpu, inference=False) == torch.float32
    assert loading.resolve_dtype("bfloat16", cpu) == torch.bfloat16
    assert loading.resolve_dtype("float32", cpu) == torch.float32


def test_the_override_wins_over_the_flags_read_but_not_over_flags_passed(cpuinfo, monkeypatch):
    cpuinfo(CPUINFO)  # amx_bf16
    monkeypatch.setenv(machine.OVERRIDE, "0")
    assert not machine.cpu_has_fast_bf16()
    assert machine.cpu_has_fast_bf16(frozenset({"amx_bf16"}))
    monkeypatch.setenv(machine.OVERRIDE, "1")
    cpuinfo(CPUINFO.replace(" avx512f amx_tile amx_bf16", ""))
    assert machine.cpu_has_fast_bf16()
    monkeypatch.setenv(machine.OVERRIDE, "")  # anything else: the flags decide
    assert not machine.cpu_has_fast_bf16()
