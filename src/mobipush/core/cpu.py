"""Which CPU this is: its model and the instruction sets that change what float arithmetic returns.

Two x86-64 CPUs can give different last digits for the same float32 program: GEMM libraries (MKL, oneDNN)
and NumPy's and MuJoCo's vector kernels pick their code by instruction set, and each choice sums in another
order. A record's last digits are therefore a fact about one *instruction-set family*; the figures of a
table (means within their confidence intervals) hold on every family. This module names the family, so a
bit-for-bit check can compare with what the same family produced, and a benchmark can say what it ran on.

Families, from the richest: ``amx`` (AVX-512 with AMX tiles, e.g. Sapphire Rapids), ``avx512`` (AVX-512F),
``avx2`` (AVX2 and FMA, e.g. an AMD EPYC of these machines), ``baseline`` (anything else, or not x86).
"""

from __future__ import annotations

import platform
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

CPUINFO = Path("/proc/cpuinfo")
FAMILIES = ("amx", "avx512", "avx2", "baseline")
"""The instruction-set families, richest first (:func:`isa_family`)."""
REPORTED_FLAGS = ("avx2", "fma", "avx512f", "avx512_bf16", "avx512_vnni", "amx_tile", "amx_bf16")
"""The ``/proc/cpuinfo`` flags a benchmark reports (those that change the kernels torch and MKL pick)."""


@dataclass(frozen=True)
class CpuInfo:
    """What :func:`cpu_info` read.

    Attributes:
        model: the CPU's model name (``platform.processor()`` where ``/proc/cpuinfo`` is missing).
        flags: the :data:`REPORTED_FLAGS` this CPU has.
        logical_cores: ``os.cpu_count()``.
    """

    model: str
    flags: tuple[str, ...]
    logical_cores: int

    @property
    def family(self) -> str:
        """One of :data:`FAMILIES`."""
        return family_of(self.flags)

    def summary(self) -> str:
        """One line: model, family, flags and cores, for a benchmark's header."""
        flags = " ".join(self.flags) or "none of " + " ".join(REPORTED_FLAGS)
        return f"{self.model} ({self.family}: {flags}; {self.logical_cores} logical cores)"


def family_of(flags) -> str:
    """The family (:data:`FAMILIES`) of a set of ``/proc/cpuinfo`` flags."""
    flags = set(flags)
    if "avx512f" in flags and "amx_tile" in flags:
        return "amx"
    if "avx512f" in flags:
        return "avx512"
    if "avx2" in flags and "fma" in flags:
        return "avx2"
    return "baseline"


def parse_cpuinfo(text: str) -> tuple[str, set[str]]:
    """``(model name, flags)`` of the first processor in ``/proc/cpuinfo``'s text (``("", set())`` if absent)."""
    model, flags = "", set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and not model:
            model = value.strip()
        elif key == "flags" and not flags:
            flags = set(value.split())
        if model and flags:
            break
    return model, flags


@lru_cache(maxsize=1)
def cpu_info() -> CpuInfo:
    """This machine's :class:`CpuInfo` (read once per process)."""
    import os

    try:
        model, flags = parse_cpuinfo(CPUINFO.read_text())
    except OSError:
        model, flags = "", set()
    return CpuInfo(model=model or platform.processor() or platform.machine(),
                   flags=tuple(f for f in REPORTED_FLAGS if f in flags), logical_cores=os.cpu_count() or 1)


def isa_family() -> str:
    """This CPU's instruction-set family (:data:`FAMILIES`)."""
    return cpu_info().family
