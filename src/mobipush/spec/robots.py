"""Robots: validated specs of a differential-drive base and its bumper, and the named presets.

A spec string is a preset, ``husky`` (the thesis's Husky with its round bumper, the default), ``husky-flat`` or
``jackal``, or ``robot:KEY=VALUE,...`` with the keys

========== =====================================================================================
length     footprint length along R_x [m]
width      footprint width along R_y [m]
bumper     ``round:RADIUS`` (a circle of that radius about the robot centre) or ``flat:WIDTH`` (a plate
           of that width across the front of the footprint, at ``length / 2``)
arc        usable half-angle of a round bumper [deg]
v_max      forward speed limit when pushing in simulation [m/s]
omega_max  yaw-rate limit [rad/s]
accel      forward acceleration limit [m/s^2] (the yaw acceleration limit is twice it, per second)
mass       base mass [kg]
========== =====================================================================================

Unset keys default to the Husky's. A robot has two limit profiles: ``sim`` (its ``v_max``, ``omega_max``,
``accel``) and ``real``, the lab's cautious one at 0.6 of the speeds and half the accelerations: the thesis's ratio
(section 5.2.2: 0.3 m/s and 0.3 rad/s against 0.5 and 0.5 in simulation), so the Husky's are the thesis's profiles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from mobipush.errors import InputError
from mobipush.spec.robot import LIMIT_PROFILES, LimitProfile, RobotGeometry

REAL_SPEED_FRACTION = 0.6
"""The real profile's speeds against the simulated ones (0.3 / 0.5, thesis section 5.2.2)."""
REAL_ACCEL_FRACTION = 0.5
"""The real profile's accelerations against the simulated ones (the shipped profiles: 0.5 / 1.0)."""

_RANGES = {
    "length": (0.2, 3.0), "width": (0.2, 3.0), "radius": (0.1, 2.0), "plate": (0.05, 3.0), "arc": (5.0, 85.0),
    "v_max": (0.05, 3.0), "omega_max": (0.05, 6.0), "accel": (0.05, 10.0), "mass": (1.0, 2000.0),
}
_KEYS = ("length", "width", "bumper", "arc", "v_max", "omega_max", "accel", "mass")


class RobotSpecError(InputError):
    """A robot spec that cannot be built; the message names the bad field."""


@dataclass(frozen=True)
class RobotSpec:
    """A differential-drive base: its geometry (footprint and bumper) and its two limit profiles.

    Args:
        name: the preset's name or the spec string it was parsed from.
        geometry: footprint, bumper and mass.
        v_max, omega_max, accel: the simulated profile's limits (m/s, rad/s, m/s^2).
    """

    name: str
    geometry: RobotGeometry
    v_max: float
    omega_max: float
    accel: float

    def __post_init__(self) -> None:
        for key in ("v_max", "omega_max", "accel"):
            _check(key, getattr(self, key))

    def limits(self, profile: str = "sim") -> LimitProfile:
        """The ``sim`` or ``real`` limit profile of this robot (the Husky's are exactly the shipped ones)."""
        if profile not in LIMIT_PROFILES:
            raise RobotSpecError(f"limit profile {profile!r}: one of {', '.join(LIMIT_PROFILES)}")
        speed, accel = (1.0, 1.0) if profile == "sim" else (REAL_SPEED_FRACTION, REAL_ACCEL_FRACTION)
        return LimitProfile(profile, v_min=0.0, v_max=round(speed * self.v_max, 6),
                            omega_max=round(speed * self.omega_max, 6), accel_max=round(accel * self.accel, 6),
                            angular_accel_max=round(2.0 * accel * self.accel, 6))

    def describe(self) -> dict:
        """The spec as plain values (``world-info --robot``, records)."""
        g = self.geometry
        bumper = {"kind": g.bumper, "reach": g.bumper_reach, "width": g.bumper_width}
        if g.bumper == "round":
            bumper |= {"radius": g.bumper_radius, "arc_deg": math.degrees(g.bumper_arc)}
        return {"robot": self.name, "length": g.length, "width": g.width, "mass": g.mass, "bumper": bumper,
                "chassis_offset": g.chassis_offset, "limits": {p: self.limits(p).__dict__ for p in LIMIT_PROFILES}}


def _check(field: str, value: float) -> None:
    low, high = _RANGES[field]
    if not (isinstance(value, int | float) and math.isfinite(value) and low <= value <= high):
        raise RobotSpecError(f"robot {field}={value!r} is outside [{low}, {high}]")


HUSKY = RobotSpec("husky", RobotGeometry(), v_max=0.5, omega_max=0.5, accel=1.0)
"""The thesis's Husky (design.md section 1): 0.99 x 0.67 m, 50 kg, a round bumper of 0.5 m radius usable over
+-35 deg; the simulation limits of section 5.1.2."""

HUSKY_FLAT = RobotSpec("husky-flat", RobotGeometry(bumper="flat", plate_width=0.57, name="husky-flat"),
                       v_max=0.5, omega_max=0.5, accel=1.0)
"""The stock Clearpath Husky A200 with its flat front bar: 990 x 670 mm, 50 kg (Clearpath's Husky datasheet;
its top speed of 1.0 m/s is above the pushing limit kept here). The bar's usable width, 0.57 m, is the chassis
width between the bar's mounts as we read it off the datasheet's drawing: an estimate, not a published figure."""

JACKAL = RobotSpec("jackal", RobotGeometry(length=0.508, width=0.430, mass=17.0, bumper="flat", plate_width=0.33,
                                           name="jackal"),
                   v_max=0.5, omega_max=0.8, accel=1.0)
"""The Clearpath Jackal: 508 x 430 mm, 17 kg, flat front (Clearpath's Jackal datasheet; top speed 2.0 m/s). The
front plate between the wheels, 0.33 m, is our estimate from the datasheet's drawing. Pushing limits: the Husky's
speed, a quicker turn for the shorter base."""

PRESETS: dict[str, RobotSpec] = {"husky": HUSKY, "husky-flat": HUSKY_FLAT, "jackal": JACKAL}


def parse_robot_spec(spec: str | RobotSpec) -> RobotSpec:
    """Turn a spec string (module docstring) into a validated :class:`RobotSpec`.

    Raises:
        RobotSpecError: an unknown name or key, a value that is not a number, or one out of range.
    """
    if isinstance(spec, RobotSpec):
        return spec
    if not isinstance(spec, str) or not spec.strip():
        raise RobotSpecError(f"robot spec must be a non-empty string, got {spec!r}")
    text = spec.strip()
    if text in PRESETS:
        return PRESETS[text]
    kind, sep, params = text.partition(":")
    if kind.strip() != "robot":
        raise RobotSpecError(f"unknown robot {kind.strip()!r}: use one of {', '.join(PRESETS)} or 'robot:key=value,...'")
    values: dict[str, object] = {}
    for item in filter(None, (p.strip() for p in params.split(","))) if sep else ():
        key, eq, raw = (s.strip() for s in item.partition("="))
        if not eq:
            raise RobotSpecError(f"robot parameter {item!r} must look like key=value")
        if key not in _KEYS:
            raise RobotSpecError(f"unknown robot parameter {key!r}; allowed: {', '.join(_KEYS)}")
        values[key] = _bumper(raw) if key == "bumper" else _number(key, raw)
    geometry = HUSKY.geometry
    changes: dict[str, object] = {"name": text}
    for key in ("length", "width", "mass"):
        if key in values:
            changes[key] = values[key]
    if "arc" in values:
        changes["bumper_arc"] = math.radians(float(values["arc"]))
    if "bumper" in values:
        shape, size = values["bumper"]
        changes |= {"bumper": shape, "bumper_radius" if shape == "round" else "plate_width": size}
    try:
        geometry = replace(geometry, **changes)
    except ValueError as err:
        raise RobotSpecError(str(err)) from None
    return RobotSpec(text, geometry, **{k: float(values.get(k, getattr(HUSKY, k))) for k in ("v_max", "omega_max",
                                                                                           "accel")})


def _number(key: str, raw: str) -> float:
    try:
        value = float(raw)
    except ValueError:
        raise RobotSpecError(f"robot {key}={raw!r} is not a number") from None
    _check(key, value)
    return value


def _bumper(raw: str) -> tuple[str, float]:
    shape, colon, size = (s.strip() for s in raw.partition(":"))
    if shape not in ("round", "flat") or not colon:
        raise RobotSpecError(f"robot bumper={raw!r} must be round:RADIUS or flat:WIDTH")
    try:
        value = float(size)
    except ValueError:
        raise RobotSpecError(f"robot bumper={raw!r}: {size!r} is not a number") from None
    _check("radius" if shape == "round" else "plate", value)
    return shape, value
