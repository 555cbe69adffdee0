"""Human-readable summaries: every quantity with its unit and a precision that suits it.

The ``--json`` output keeps the raw keys and full precision; this module only decides what a person reads.
A key's unit comes from :data:`KNOWN_UNITS` or from its suffix (``_m``, ``_mm``, ``_ms``, ``_s``, ``_deg``, ...).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

Formatter = Callable[[float], str]


def with_unit(spec: str, unit: str, scale: float = 1.0) -> Formatter:
    """A formatter writing ``scale * value`` with format ``spec`` and then ``unit``."""
    return lambda v: f"{scale * v:{spec}} {unit}"


metres = with_unit(".3f", "m")
millimetres = with_unit(".1f", "mm")
degrees = with_unit(".2f", "deg")
seconds = with_unit(".1f", "s")
milliseconds = with_unit(".2f", "ms")
percent = with_unit(".1f", "%", 100.0)
"""A fraction in [0, 1] as a percentage."""
nats = with_unit(".3f", "nats")


def plain(v: float) -> str:
    return f"{v:.4g}"


KNOWN_UNITS: dict[str, Formatter] = {
    "accuracy": metres, "time": seconds, "path_length_object": metres, "path_length_robot": metres,
    "goal": with_unit("g", "m"), "coverage": percent, "nll": nats, "best_validation": nats, "validation_nll": nats,
    "best_success_rate": percent, "success_rate": percent, "mass": with_unit(".3g", "kg"),
    "robot_mass": with_unit(".3g", "kg"), "bumper_reach": metres, "bumper_width": metres,
    "friction": plain, "face_length": metres, "sim_dt": with_unit("g", "ms", 1e3),
    "control_dt": with_unit("g", "ms", 1e3),
    "effective_samples": plain, "inference_ms_per_batch": milliseconds, "train_seconds": seconds,
    "best_mean_reward": lambda v: f"{v:.1f}",
    "ms_per_step": milliseconds, "pytorch_mppi_ms_per_step": milliseconds,
}
"""Units of keys whose names carry none."""

_SUFFIXES: tuple[tuple[str, Formatter], ...] = (
    ("_mm_at_horizon", millimetres), ("_deg_at_horizon", degrees), ("_mm", millimetres), ("_ms", milliseconds),
    ("_deg", degrees), ("_seconds", seconds), ("_s", seconds), ("_m", metres), ("_rate", percent),
    ("_fraction", percent), ("_gflops", with_unit(".1f", "GFLOP/s")),
)

LABELS: dict[str, str] = {
    "path_length_object": "object path", "path_length_robot": "robot path", "stop_reason": "stopped",
    "success_at_0_2": "within 0.2 m", "success_at_0_1": "within 0.1 m", "steps": "control periods",
    "time": "pushing time", "nll": "NLL", "coverage": "95% coverage",
    "position_error_mm_at_horizon": "position error at the horizon",
    "angle_error_deg_at_horizon": "angle error at the horizon", "inference_ms_per_batch": "inference per batch",
    "inference_batch": "batch size", "windows": "test windows", "best_validation": "best validation NLL",
    "planning_ms": "planning time", "train_seconds": "training time",
    "ms_per_step": "engine step", "pytorch_mppi_ms_per_step": "pytorch-mppi step", "act_ms": "act (control period)",
    "forward_ms": "bare forward passes", "phases_ms": "phases", "act_p99_ms": "act, 99th percentile",
}
"""Labels of keys that read badly with underscores turned into spaces."""


def unit_for(key: str) -> Formatter | None:
    """The formatter for a key's numbers, or None when the key has no known unit."""
    if key in KNOWN_UNITS:
        return KNOWN_UNITS[key]
    for suffix, fmt in _SUFFIXES:
        if key.endswith(suffix):
            return fmt
    return None


def label_for(key: str) -> str:
    """How a key reads: :data:`LABELS`, or the key with its unit suffix dropped (the value shows the unit)."""
    if key in LABELS:
        return LABELS[key]
    for suffix, _ in _SUFFIXES:
        if key.endswith(suffix) and key not in KNOWN_UNITS and len(key) > len(suffix):
            key = key[: -len(suffix)]
            break
    return key.replace("_", " ")


def format_value(key: str, value) -> str:
    """``value`` of ``key`` as a person reads it: numbers with their unit, booleans as yes/no, lists in brackets,
    nested mappings as ``k=v`` pairs."""
    fmt = unit_for(key)
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None:
        return "-"
    if isinstance(value, int) and fmt is None:
        return f"{value:,}"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return (fmt or plain)(value)
    if isinstance(value, list | tuple):
        if fmt is not None and value and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            unit = fmt(0.0).split(" ", 1)
            numbers = [fmt(float(v)).split(" ", 1)[0] for v in value]
            return f"({', '.join(numbers)})" + (f" {unit[1]}" if len(unit) == 2 else "")
        return "(" + ", ".join(format_value(key, v) for v in value) + ")"
    if isinstance(value, Mapping):
        return ", ".join(f"{label_for(k)} {format_value(k, v)}" for k, v in value.items())
    if isinstance(value, int | float):  # numpy scalars
        return format_value(key, float(value) if fmt is not None or isinstance(value, float) else int(value))
    return str(value)


def summary_lines(obj: Mapping) -> list[str]:
    """One aligned ``label: value`` line per entry of ``obj``."""
    labels = {key: label_for(key) for key in obj}
    width = max((len(v) for v in labels.values()), default=0)
    return [f"{labels[key]:>{width}}: {format_value(key, value)}" for key, value in obj.items()]
