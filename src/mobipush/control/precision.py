"""The rollout's matmul precision, chosen by measuring this CPU rather than by what it says it supports.

bfloat16 matmuls are about 1.4x faster than float32 on CPUs with AMX or AVX512-BF16 for large batches, and 20x
slower on CPUs without them (an AVX2-only EPYC: 620 ms against 38-57 ms at K = 256), where torch emulates them.
bfloat16 also costs accuracy: the free suite with bfloat16 batches (``bench --precision batch``) ends its pushes
0.028 m further from the goal than float32 (README, "Throughput"). So ``matmul_dtype="auto"`` takes bfloat16
only where oneDNN reports native support, a timing of the controller's own forward pass (its layers, its number of
samples, this process's thread count) shows it at least :data:`BF16_MIN_SPEEDUP` times faster, *and* the rollout
needs the time: float32 would not fit its budget (:data:`FLOAT32_BUDGET_SHARE` of the control period, the rollout's
horizon of forward passes times :data:`STEP_OVER_FORWARDS`). Where float32 fits, a faster bfloat16 buys nothing a
10 Hz controller can use and costs accuracy and reproducibility: on an AVX-512 EPYC with native bfloat16 the demo
at float32 gives the AVX2 EPYC's records bit for bit, in bfloat16 pushes of its own (``results/precision/``). A
forced ``"bfloat16"`` that times slower than float32 warns with both times.

Timings are kept per CPU, torch version, thread count, layer shapes and batch size in a JSON file under
``$MOBIPUSH_CACHE_DIR`` (default ``~/.cache/mobipush``), so each is measured once per machine and a later
process picks the same precision without timing again.
"""

from __future__ import annotations

import json
import os
import statistics
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from mobipush.core.cpu import cpu_info
from mobipush.core.io import atomic_write_bytes

BF16_MIN_SPEEDUP = 1.1
"""How much faster bfloat16 must time than float32 for ``auto`` to take it (its accuracy cost is not free)."""
FLOAT32_BUDGET_SHARE = 0.8
"""The share of the control period a float32 rollout may take before ``auto`` looks at bfloat16."""
STEP_OVER_FORWARDS = 1.5
"""A rollout step's time over its bare forward passes (1.3-1.7 measured on the EPYCs: the work around the
matmuls), to estimate a step from a timing of one pass."""
CACHE_VARIABLE = "MOBIPUSH_CACHE_DIR"
CACHE_FILE = "matmul-precision.json"
TIMED_PASSES = 5
"""Forward passes per timing (the median of three timings is kept)."""


@dataclass(frozen=True)
class PrecisionTiming:
    """One forward pass of a batch in each precision [ms]."""

    samples: int
    float32_ms: float
    bfloat16_ms: float

    @property
    def bfloat16_speedup(self) -> float:
        return self.float32_ms / self.bfloat16_ms


def native_bfloat16(device: torch.device) -> bool:
    """Whether the device runs bfloat16 matmuls natively (CUDA; a CPU whose oneDNN reports bf16 support)."""
    if device.type == "cpu":
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    return device.type == "cuda"


def cache_path() -> Path:
    """The JSON file that keeps the timings (``$MOBIPUSH_CACHE_DIR/matmul-precision.json``)."""
    folder = os.environ.get(CACHE_VARIABLE) or Path.home() / ".cache" / "mobipush"
    return Path(folder) / CACHE_FILE


Timer = Callable[[str, int], float]
"""``timer(dtype, samples) -> ms``: one forward pass of ``samples`` inputs in ``dtype`` (injectable for tests)."""


class PrecisionChooser:
    """Times float32 against bfloat16 on one model's forward pass and decides by it.

    Args:
        timer: see :data:`Timer`.
        key: what the timings depend on besides the batch size (CPU, torch, threads, layer shapes), asked at
            each timing (the thread count may change); the cache keeps timings per key and batch size.
        device: where the matmuls run.
        cache: the JSON file of kept timings (None: keep them in this process only).
    """

    def __init__(self, timer: Timer, key: Callable[[], str], device: torch.device, cache: Path | None = None):
        self.timer, self.key, self.device, self.cache = timer, key, device, cache
        self._timings: dict[str, PrecisionTiming] = {}
        self._warned: set[str] = set()

    def timing(self, samples: int) -> PrecisionTiming:
        """The timing of ``samples`` inputs: kept, cached on disk, or measured now."""
        name = f"{self.key()}|{samples}"
        if name in self._timings:
            return self._timings[name]
        stored = self._read().get(name)
        try:
            timing = PrecisionTiming(samples, float(stored["float32_ms"]), float(stored["bfloat16_ms"]))
        except (TypeError, KeyError, ValueError):  # not cached, or a damaged entry: measure it
            timing = PrecisionTiming(samples, self.timer("float32", samples), self.timer("bfloat16", samples))
            self._write(name, timing)
        self._timings[name] = timing
        return timing

    def auto(self, samples: int, passes: int | None = None, budget_ms: float | None = None) -> str:
        """``"bfloat16"`` where it is native, times :data:`BF16_MIN_SPEEDUP` times faster, and (given a budget) is
        needed: ``passes`` float32 forward passes of ``samples`` inputs, times :data:`STEP_OVER_FORWARDS`, would take
        more than ``budget_ms``; else ``"float32"``. Without ``passes`` and ``budget_ms``: wherever it is faster."""
        if not native_bfloat16(self.device):
            return "float32"  # emulated bfloat16 is never faster: not worth a timing
        timing = self.timing(samples)
        if timing.bfloat16_speedup < BF16_MIN_SPEEDUP:
            return "float32"
        if passes is not None and budget_ms is not None and self.float32_fits(timing, passes, budget_ms):
            return "float32"
        return "bfloat16"

    @staticmethod
    def float32_fits(timing: PrecisionTiming, passes: int, budget_ms: float) -> bool:
        """Whether ``passes`` float32 forward passes and the work around them fit in ``budget_ms``."""
        return passes * timing.float32_ms * STEP_OVER_FORWARDS <= budget_ms

    def check_forced(self, samples: int) -> str | None:
        """For a forced bfloat16: a warning (issued once per batch size, and returned) when it times slower than
        float32 here; None otherwise."""
        timing = self.timing(samples)
        name = f"{self.key()}|{samples}"
        if timing.bfloat16_ms <= timing.float32_ms or name in self._warned:
            return None
        self._warned.add(name)
        message = (f"bfloat16 matmuls are slower than float32 on this CPU ({cpu_info().model}, "
                   f"{cpu_info().family}): {timing.bfloat16_ms:.1f} ms against {timing.float32_ms:.1f} ms per forward "
                   f"pass of {samples} samples; matmul_dtype='auto' would use float32")
        warnings.warn(message, RuntimeWarning, stacklevel=4)
        return message

    def _read(self) -> dict:
        if self.cache is None or not self.cache.exists():
            return {}
        try:
            data = json.loads(self.cache.read_text())
        except (OSError, ValueError):
            return {}  # a damaged cache is measured anew and rewritten
        return data if isinstance(data, dict) else {}

    def _write(self, name: str, timing: PrecisionTiming) -> None:
        if self.cache is None:
            return
        data = self._read()
        data[name] = {"float32_ms": round(timing.float32_ms, 4),
                                                "bfloat16_ms": round(timing.bfloat16_ms, 4)}
        try:
            self.cache.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(self.cache, json.dumps(data, indent=1, sort_keys=True).encode())
        except OSError:
            pass  # a read-only home: the timing is kept in this process only


def forward_timer(model, layers_for: Callable[[str], object], per_member: bool, device: torch.device) -> Timer:
    """A :data:`Timer` of ``model.forward_layers`` on ``layers_for(dtype)`` (a :class:`LayerStack`), as the
    rollout runs it (into a workspace on the CPU)."""

    def timer(dtype: str, samples: int) -> float:
        layers = layers_for(dtype)
        z = torch.zeros((samples, layers.weights[0].shape[1]), dtype=layers.dtype, device=device)
        workspace = layers.workspace(samples) if per_member else None
        sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
        with torch.inference_mode():
            model.forward_layers(z, layers, per_member, workspace)  # warm-up
            runs = []
            for _ in range(3):
                sync()
                start = time.perf_counter()
                for _ in range(TIMED_PASSES):
                    model.forward_layers(z, layers, per_member, workspace)
                sync()
                runs.append(1e3 * (time.perf_counter() - start) / TIMED_PASSES)
        return statistics.median(runs)

    return timer


def chooser_key(layers, device: torch.device) -> str:
    """What a timing depends on besides the batch size: CPU (or GPU), torch, threads and the layer shapes."""
    info = cpu_info()
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else f"{info.model} [{' '.join(info.flags)}]"
    shapes = "x".join(f"{w.shape[0]}:{w.shape[1]}-{w.shape[2]}" for w in layers.weights)
    return f"{where}|torch {torch.__version__}|{torch.get_num_threads()} threads|{shapes}"
