"""Pushable objects: validated specs and the named presets of the thesis.

A spec string is ``box``, ``extra-box``, ``cylinder`` or a parametrised form such as
``box:length=0.48,width=0.32,height=0.32,mass=4,friction=0.3`` or
``cylinder:radius=0.2,height=0.4,mass=3,friction=0.3``.

Object frame O: x points from the pushed face into the object (the push direction at centred contact),
y along the pushed face. For a box ``length`` is the pushed face (L, along y) and ``width`` its depth
(W, along x), matching the thesis's "0.48 x 0.32 x 0.32 m (L x W x H)".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from mobipush.errors import InputError

ObjectKind = Literal["box", "cylinder"]

_DIMENSION_RANGE = (0.02, 3.0)  # m
_MASS_RANGE = (0.01, 200.0)  # kg
_FRICTION_RANGE = (0.0, 2.0)


class ObjectSpecError(InputError):
    """An object spec that cannot be built; the message names the bad field."""


@dataclass(frozen=True)
class ObjectSpec:
    """Geometry, mass and nominal floor friction of a pushable object.

    Args:
        kind: ``"box"`` or ``"cylinder"`` (upright).
        length: box face pushed by the robot, along O_y [m] (box only).
        width: box depth along O_x [m] (box only).
        height: height [m].
        radius: cylinder radius [m] (cylinder only).
        mass: mass [kg].
        friction: nominal Coulomb friction coefficient against the floor.
        name: label used in reports.
    """

    kind: ObjectKind
    height: float
    mass: float
    friction: float
    length: float = 0.0
    width: float = 0.0
    radius: float = 0.0
    name: str = "custom"

    def __post_init__(self) -> None:
        if self.kind not in ("box", "cylinder"):
            raise ObjectSpecError(f"object kind must be 'box' or 'cylinder', got {self.kind!r}")
        dims = ("length", "width", "height") if self.kind == "box" else ("radius", "height")
        for field in dims:
            _check_range(field, getattr(self, field), _DIMENSION_RANGE)
        _check_range("mass", self.mass, _MASS_RANGE)
        _check_range("friction", self.friction, _FRICTION_RANGE, low_inclusive=False)

    @property
    def face_length(self) -> float:
        """L: extent of the pushed side along O_y [m] (the cylinder's diameter)."""
        return self.length if self.kind == "box" else 2.0 * self.radius

    @property
    def half_depth(self) -> float:
        """Distance from the object centre to the pushed face along O_x [m]."""
        return 0.5 * self.width if self.kind == "box" else self.radius

    @property
    def footprint_radius(self) -> float:
        """Radius of the smallest circle about the centre that holds the footprint [m]."""
        if self.kind == "box":
            return 0.5 * math.hypot(self.length, self.width)
        return self.radius


def _check_range(field: str, value: float, bounds: tuple[float, float], low_inclusive: bool = True) -> None:
    low, high = bounds
    ok_low = value >= low if low_inclusive else value > low
    if not (isinstance(value, (int, float)) and math.isfinite(value) and ok_low and value <= high):
        bracket = "[" if low_inclusive else "("
        raise ObjectSpecError(f"object {field}={value!r} is outside {bracket}{low}, {high}]")


THESIS_BOX = ObjectSpec("box", length=0.48, width=0.32, height=0.32, mass=4.0, friction=0.3, name="box")
# Appendix B.2 gives no numbers for the plastic box beyond "a different material and a slightly
# different shape": we pick a lighter, slightly larger box with grippier plastic.
EXTRA_BOX = ObjectSpec("box", length=0.52, width=0.36, height=0.30, mass=2.5, friction=0.4, name="extra-box")
# Appendix B.1's cylinder, upright; the thesis gives no size, so a bin-sized one.
CYLINDER = ObjectSpec("cylinder", radius=0.2, height=0.4, mass=3.0, friction=0.3, name="cylinder")
PRESETS: dict[str, ObjectSpec] = {"box": THESIS_BOX, "extra-box": EXTRA_BOX, "cylinder": CYLINDER}

_PARAMETERS = {
    "box": ("length", "width", "height", "mass", "friction"),
    "cylinder": ("radius", "height", "mass", "friction"),
}


def parse_object_spec(spec: str | ObjectSpec) -> ObjectSpec:
    """Turn a spec string (module docstring) into a validated :class:`ObjectSpec`.

    Unset parameters of a parametrised spec default to the preset of that kind.

    Raises:
        ObjectSpecError: unknown name or parameter, a value that is not a number, or out of range.
    """
    if isinstance(spec, ObjectSpec):
        return spec
    if not isinstance(spec, str) or not spec.strip():
        raise ObjectSpecError(f"object spec must be a non-empty string, got {spec!r}")
    text = spec.strip()
    if text in PRESETS:
        return PRESETS[text]
    kind, sep, params = text.partition(":")
    kind = kind.strip()
    if kind not in _PARAMETERS:
        raise ObjectSpecError(
            f"unknown object {kind!r}: use one of {sorted(PRESETS)} or 'box:key=value,...' / 'cylinder:...'"
        )
    values: dict[str, float] = {}
    for item in filter(None, (p.strip() for p in params.split(","))) if sep else ():
        key, eq, raw = item.partition("=")
        key = key.strip()
        if not eq:
            raise ObjectSpecError(f"object parameter {item!r} must look like key=value")
        if key not in _PARAMETERS[kind]:
            raise ObjectSpecError(f"unknown {kind} parameter {key!r}; allowed: {', '.join(_PARAMETERS[kind])}")
        try:
            values[key] = float(raw)
        except ValueError:
            raise ObjectSpecError(f"object {key}={raw.strip()!r} is not a number") from None
    base = THESIS_BOX if kind == "box" else CYLINDER
    return replace(base, name=text, **values)


RANDOM_OBJECT_RANGES: dict[str, tuple[float, float]] = {
    "length": (0.30, 0.60), "width": (0.20, 0.45), "radius": (0.12, 0.28), "height": (0.25, 0.40),
    "mass": (1.0, 8.0), "friction": (0.2, 0.6),
}
"""Uniform ranges of :func:`random_object_spec` (mass log-uniform); they hold the presets' values."""


def random_object_spec(rng, cylinder_fraction: float = 0.3) -> str:
    """A random box or upright cylinder as a spec string (``box:length=...``), its parameters drawn from
    :data:`RANDOM_OBJECT_RANGES` with ``rng`` (a numpy Generator): the objects of a multi-object dataset."""
    r = RANDOM_OBJECT_RANGES
    kind = "cylinder" if rng.uniform() < cylinder_fraction else "box"
    names = ("radius", "height") if kind == "cylinder" else ("length", "width", "height")
    values = {name: rng.uniform(*r[name]) for name in names}
    values["mass"] = float(np.exp(rng.uniform(np.log(r["mass"][0]), np.log(r["mass"][1]))))
    values["friction"] = rng.uniform(*r["friction"])
    text = f"{kind}:" + ",".join(f"{name}={value:.3f}" for name, value in values.items())
    parse_object_spec(text)  # validates
    return text
