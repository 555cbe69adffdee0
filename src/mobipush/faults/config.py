"""What can go wrong in a real lab, as one typed, validated and recorded setting (design.md section 8).

One spelling everywhere: ``mobipush push --fault KEY=VALUE`` (repeatable), a suite's ``[faults]`` table, and the
``faults`` field of every episode record. Values:

==================  ===================  ==============================================================
key                 value                meaning
==================  ===================  ==============================================================
``pose_noise``      ``POS_M,ANGLE_DEG``  Gaussian noise on the poses the controller sees
``dropout``         ``RATE,MAX_BURST_S`` fraction of control periods without a new pose, in bursts up to
                                         that long (the controller sees the last pose and its age)
``latency``         ``S``                age of the state the controller sees, and the delay before its
                                         command acts (each ``S``; fractions of a period are exact)
``friction_patch``  ``FACTOR``           a strip of floor across the path (from 30 % to 70 % of the way
                                         from the object's start to the goal) where the object's
                                         friction is multiplied by ``FACTOR``
``mass``            ``FACTOR``           the object's mass times ``FACTOR`` (the model is not told)
``friction``        ``FACTOR``           the whole floor's friction times ``FACTOR`` (not told either)
``shove``           ``N_S``              a lateral impulse on the object when it has come half way to
                                         the goal [N s]; positive pushes it to the left of the line from
                                         its start to the goal
==================  ===================  ==============================================================

``friction`` is this project's addition to design.md's keys (the issue's "friction mismatch").
Sensing faults (noise, dropout, latency) change only what the controller sees; episodes are scored on the true
states. Every fault is drawn from the episode's seed, on streams of its own: a run with faults has the same
Table 4.2 start and floor friction as the clean run of that seed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields

from mobipush.errors import InputError

FAULT_KEYS = ("pose_noise", "dropout", "latency", "friction_patch", "mass", "friction", "shove")
"""The fault keys, in the order reports list them."""

MAX_LATENCY = 2.0
"""Longest latency accepted [s]: beyond it a push is not controllable at 10 Hz."""


class FaultError(InputError):
    """A fault key or value that cannot be used; the message names it."""


def _numbers(key: str, value, count: int) -> tuple[float, ...]:
    """``value`` (``"a,b"``, a number, or a list) as ``count`` finite floats."""
    if isinstance(value, str):
        parts = [p.strip() for p in value.split(",")]
        try:
            numbers = tuple(float(p) for p in parts)
        except ValueError:
            raise FaultError(f"fault {key}={value!r}: expected {count} comma-separated number(s)") from None
    elif isinstance(value, int | float) and not isinstance(value, bool):
        numbers = (float(value),)
    elif isinstance(value, list | tuple):
        try:
            numbers = tuple(float(v) for v in value)
        except (TypeError, ValueError):
            raise FaultError(f"fault {key}={value!r}: expected {count} number(s)") from None
    else:
        raise FaultError(f"fault {key}={value!r}: expected {count} number(s)")
    if len(numbers) != count or not all(math.isfinite(v) for v in numbers):
        raise FaultError(f"fault {key}={value!r}: expected {count} finite number(s)")
    return numbers


@dataclass(frozen=True)
class FaultConfig:
    """The faults of an episode; ``None`` leaves a fault out (the default: none at all).

    Args:
        pose_noise: ``(position std [m], angle std [deg])`` of the noise on the robot's and the object's poses.
        dropout: ``(rate, max burst [s])``: the fraction of control periods without a new pose, in bursts of
            one period up to the max burst (uniform in length).
        latency: the state's age and the command's delay [s].
        friction_patch: friction factor in the strip across the path.
        mass: the object's mass factor.
        friction: the whole floor's friction factor.
        shove: the lateral impulse half way [N s] (its sign: left or right).
    """

    pose_noise: tuple[float, float] | None = None
    dropout: tuple[float, float] | None = None
    latency: float | None = None
    friction_patch: float | None = None
    mass: float | None = None
    friction: float | None = None
    shove: float | None = None

    def __post_init__(self) -> None:
        if self.pose_noise is not None:
            position, angle = _numbers("pose_noise", self.pose_noise, 2)
            if not (0 <= position <= 0.5 and 0 <= angle <= 45):
                raise FaultError(f"fault pose_noise={position:g},{angle:g}: position std must be in [0, 0.5] m and "
                                 "angle std in [0, 45] deg")
            object.__setattr__(self, "pose_noise", (position, angle))
        if self.dropout is not None:
            rate, burst = _numbers("dropout", self.dropout, 2)
            if not (0 <= rate < 1):
                raise FaultError(f"fault dropout rate={rate:g} must be in [0, 1)")
            if not (0 < burst <= 10):
                raise FaultError(f"fault dropout max burst={burst:g} s must be in (0, 10]")
            object.__setattr__(self, "dropout", (rate, burst))
        if self.latency is not None:
            (latency,) = _numbers("latency", self.latency, 1)
            if not (0 <= latency <= MAX_LATENCY):
                raise FaultError(f"fault latency={latency:g} s must be in [0, {MAX_LATENCY:g}]")
            object.__setattr__(self, "latency", latency)
        for key in ("friction_patch", "mass", "friction"):
            value = getattr(self, key)
            if value is not None:
                (factor,) = _numbers(key, value, 1)
                if not (0.05 <= factor <= 10):
                    raise FaultError(f"fault {key}={factor:g} must be a factor in [0.05, 10]")
                object.__setattr__(self, key, factor)
        if self.shove is not None:
            (impulse,) = _numbers("shove", self.shove, 1)
            if abs(impulse) > 100:
                raise FaultError(f"fault shove={impulse:g} N s must be within +-100")
            object.__setattr__(self, "shove", impulse)

    # ------------------------------------------------------------------ spellings
    @classmethod
    def parse(cls, options: Iterable[str]) -> FaultConfig:
        """From ``KEY=VALUE`` strings (the CLI's repeatable ``--fault``); a key given twice is refused."""
        values: dict[str, str] = {}
        for option in options:
            key, sep, value = str(option).partition("=")
            key = key.strip()
            if not sep or not value.strip():
                raise FaultError(f"fault {option!r} must be KEY=VALUE with KEY one of {', '.join(FAULT_KEYS)}")
            if key in values:
                raise FaultError(f"fault {key} given twice")
            values[key] = value.strip()
        return cls.from_mapping(values)

    @classmethod
    def from_mapping(cls, values: Mapping | None) -> FaultConfig:
        """From a mapping (a suite's ``[faults]`` table, a record's ``faults`` field); unknown keys are refused."""
        values = dict(values or {})
        unknown = sorted(set(values) - set(FAULT_KEYS))
        if unknown:
            raise FaultError(f"unknown fault key(s) {unknown}; known: {', '.join(FAULT_KEYS)}")
        return cls(**{k: v for k, v in values.items() if v is not None})

    def to_dict(self) -> dict:
        """The faults that are set, JSON-able (lists for pairs): what records and ``suite.json`` keep."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None:
                out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    def merged(self, other: FaultConfig) -> FaultConfig:
        """These faults with ``other``'s set ones on top."""
        return FaultConfig.from_mapping({**self.to_dict(), **other.to_dict()})

    @property
    def active(self) -> bool:
        """Whether any fault is set."""
        return bool(self.to_dict())

    @property
    def senses(self) -> bool:
        """Whether a sensing or timing fault is set (what the controller sees, or when its command acts)."""
        return any(v is not None for v in (self.pose_noise, self.dropout, self.latency))

    def label(self) -> str:
        """A short readable name: ``clean`` or ``latency=0.1 mass=1.5``."""
        parts = [f"{k}={','.join(f'{x:g}' for x in v) if isinstance(v, list) else f'{v:g}'}"
                 for k, v in self.to_dict().items()]
        return " ".join(parts) or "clean"


NO_FAULTS = FaultConfig()
