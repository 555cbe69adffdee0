"""Goals with a heading: the guide curve a pose goal's critics follow.

A point goal's angle critic (C4, eq 4.11) asks the object to face the goal. For a pose goal ``(x_g, y_g, psi)``
the object must also arrive facing ``psi``, and a box pushed on its face only turns by being pushed along a curve
no tighter than the robot can steer it, so facing the goal is wrong wherever the goal is not straight ahead along
``psi``. The guide is the shortest path of bounded curvature from the object's pose when the goal was set to the
goal pose: a Dubins path (Dubins, 1957) of turning radius ``radius``, one of the six words LSL, RSR, LSR, RSL, RLR,
LRL in the closed form of Shkel and Lumelsky (2001), each candidate checked by integrating it to its end. At a point
``p`` the heading the object should have is that of a vector field that leads onto the curve (Nelson, Barber,
McLain and Beard, 2007, for straight lines):

    psi_ref(p) = tau(q) - atan(gain * e(p)),

with ``q`` the curve's nearest sample to ``p``, ``tau(q)`` its tangent direction there and ``e(p)`` the signed lateral
offset of ``p`` from the curve (left positive): on the curve ``psi_ref = tau``, at the goal ``psi``; off it the field
turns towards it, at most 90 degrees. The distance still to go is measured along the curve, as a corridor's is
(eq 4.16): with ``R(q)`` the curve's length from ``q`` to the goal, ``a`` the offset of ``p`` along ``tau(q)`` and
``e`` across it,

    d(p) = hypot(R(q) - a, e),

which is the arc length left on the curve, the plain distance past the goal, and continuous from sample to sample.
The distance critics then reward progress along the curve, which may first lead away from the goal (a pose behind
a turn), where the straight distance would pull the object onto the direct line and the wrong heading. Only the
nearest-sample lookup runs per rollout state: ``(..., 2)`` against ``(N, 2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.interpolate import CubicHermiteSpline

from mobipush.errors import InputError
from mobipush.geometry import wrap_angle

GUIDE_SPACING = 0.05
"""Metres between the guide curve's samples."""

_TAU = 2.0 * math.pi


def _mod(angle: float) -> float:
    return angle % _TAU


def _dubins_words(alpha: float, beta: float, d: float) -> list[tuple[str, float, float, float]]:
    """The candidate words ``(word, t, p, q)`` in units of the turning radius, for the normalised problem: start
    heading ``alpha`` and goal heading ``beta`` relative to the start-goal line, the goal ``d`` radii away."""
    sa, sb, ca, cb, cab = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta), math.cos(alpha - beta)
    words = []
    p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
    if p2 >= 0:
        tmp = math.atan2(cb - ca, d + sa - sb)
        words.append(("LSL", _mod(-alpha + tmp), math.sqrt(p2), _mod(beta - tmp)))
    p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
    if p2 >= 0:
        tmp = math.atan2(ca - cb, d - sa + sb)
        words.append(("RSR", _mod(alpha - tmp), math.sqrt(p2), _mod(-beta + tmp)))
    p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        words.append(("LSR", _mod(-alpha + tmp), p, _mod(-beta + tmp)))
    p2 = -2 + d * d + 2 * cab - 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        words.append(("RSL", _mod(alpha - tmp), p, _mod(beta - tmp)))
    tmp = (6 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8
    if abs(tmp) <= 1:
        p = _mod(_TAU - math.acos(tmp))
        t = _mod(alpha - math.atan2(ca - cb, d - sa + sb) + p / 2)
        words.append(("RLR", t, p, _mod(alpha - beta - t + p)))
    tmp = (6 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8
    if abs(tmp) <= 1:
        p = _mod(_TAU - math.acos(tmp))
        t = _mod(-alpha - math.atan2(ca - cb, d + sa - sb) + p / 2)
        words.append(("LRL", t, p, _mod(beta - alpha - t + p)))
    return words


def _trace(start: np.ndarray, word: str, lengths: tuple[float, ...], radius: float, spacing: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """Sample the path ``word`` (segments L, S, R of ``lengths`` [m]) from the pose ``start``: ``(N, 2)`` points and
    ``(N,)`` headings, the last sample the path's end."""
    x, y, heading = (float(v) for v in start)
    points, headings = [(x, y)], [heading]
    for kind, length in zip(word, lengths, strict=True):
        if length < 1e-9:  # a word with an empty segment (straight ahead: an S alone)
            continue
        n = max(1, int(math.ceil(length / spacing)))
        s = np.linspace(0.0, length, n + 1)[1:]
        if kind == "S":
            px, py, ph = x + s * math.cos(heading), y + s * math.sin(heading), np.full(n, heading)
        else:
            turn = 1.0 if kind == "L" else -1.0
            cx, cy = x - turn * radius * math.sin(heading), y + turn * radius * math.cos(heading)
            ph = heading + turn * s / radius
            px, py = cx + turn * radius * np.sin(ph), cy - turn * radius * np.cos(ph)
        points += list(zip(px, py, strict=True))
        headings += list(ph)
        x, y, heading = float(px[-1]), float(py[-1]), float(ph[-1])
    return np.array(points), np.array(headings)


def hermite_path(start, goal, stretch: float = 1.0, spacing: float = GUIDE_SPACING) -> tuple[np.ndarray, np.ndarray]:
    """The cubic Hermite curve from the pose ``start`` to ``goal`` whose end tangents are the two headings, each
    ``stretch`` times the start-goal distance long (smooth, but its curvature is not bounded), sampled about
    ``spacing`` apart: ``(N, 2)`` points and ``(N,)`` tangent directions."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    length = float(np.hypot(*(goal[0:2] - start[0:2])))
    slopes = stretch * length * np.array([[math.cos(start[2]), math.sin(start[2])],
                                          [math.cos(goal[2]), math.sin(goal[2])]])
    curve = CubicHermiteSpline([0.0, 1.0], np.stack([start[0:2], goal[0:2]]), slopes, axis=0)
    s = np.linspace(0.0, 1.0, max(2, int(math.ceil(1.5 * length / spacing)) + 1))
    velocity = curve.derivative()(s)
    return curve(s), np.arctan2(velocity[:, 1], velocity[:, 0])


GUIDE_CURVES = ("dubins", "hermite")
"""The guide curves a pose goal may follow (:meth:`PoseGuide.between`)."""


def dubins_path(start, goal, radius: float, spacing: float = GUIDE_SPACING) -> tuple[np.ndarray, np.ndarray]:
    """The shortest path of turning radius ``radius`` [m] from the pose ``start (x, y, theta)`` to ``goal (x, y,
    psi)`` [m, rad], sampled about ``spacing`` apart: ``(N, 2)`` points and ``(N,)`` tangent directions."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    dx, dy = goal[0:2] - start[0:2]
    phi = math.atan2(dy, dx)
    d = math.hypot(dx, dy) / radius
    alpha, beta = _mod(start[2] - phi), _mod(goal[2] - phi)
    best = None
    for word, t, p, q in _dubins_words(alpha, beta, d):
        lengths = (t * radius, p * radius, q * radius)
        points, headings = _trace(start, word, lengths, radius, spacing)
        end_error = math.hypot(*(points[-1] - goal[0:2])) + radius * abs(math.remainder(headings[-1] - goal[2], _TAU))
        if end_error < 1e-6 * max(1.0, radius) and (best is None or sum(lengths) < best[0]):
            best = (sum(lengths), points, headings)
    if best is None:  # cannot happen for distinct poses (some word always fits): a straight stub along psi
        raise InputError(f"no Dubins path from {start.tolist()} to {goal.tolist()} with radius {radius}")
    return best[1], best[2]


@dataclass(frozen=True)
class PoseGuide:
    """The guide curve of one pose goal and its heading field.

    Attributes:
        points: ``(N, 2)`` samples of the curve in W, from the object's start to the goal [m].
        tangents: ``(N,)`` the curve's direction at each sample [rad].
        goal_yaw: the goal heading ``psi`` [rad].
        gain: ``gain`` of the field [1/m]: how sharply an object off the curve turns back to it.
    """

    points: np.ndarray
    tangents: np.ndarray
    goal_yaw: float
    gain: float = 1.0
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def remaining(self) -> np.ndarray:
        """``(N,)`` the curve's length from each sample to the goal [m] (polyline)."""
        steps = np.hypot(*np.diff(self.points, axis=0).T)
        return np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])

    @classmethod
    def between(cls, start, goal, gain: float = 1.0, curve: str = "hermite", stretch: float = 1.4,
                radius: float = 1.0) -> PoseGuide:
        """The guide from the object pose ``start (x, y, theta)`` to the goal pose ``goal (x, y, psi)`` [m, rad]: the
        :func:`hermite_path` with tangents ``stretch`` times the distance long, or with ``curve="dubins"`` the
        :func:`dubins_path` of turning radius ``radius`` [m]."""
        if curve not in GUIDE_CURVES:
            raise InputError(f"pose guide curve={curve!r}: choose one of {', '.join(GUIDE_CURVES)}")
        start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
        if start.shape != (3,) or goal.shape != (3,) or not (np.all(np.isfinite(start)) and np.all(np.isfinite(goal))):
            raise InputError(f"a pose guide needs finite (x, y, yaw) start and goal, got {start.tolist()}, "
                             f"{goal.tolist()}")
        if not all(math.isfinite(v) and v > 0 for v in (gain, stretch, radius)):
            raise InputError(f"pose guide gain={gain}, stretch={stretch}, radius={radius} must be positive")
        if float(np.hypot(*(goal[0:2] - start[0:2]))) < 1e-6:  # on the goal already: a stub along psi
            points = goal[None, 0:2] + np.outer(np.linspace(-0.1, 0.0, 3), [math.cos(goal[2]), math.sin(goal[2])])
            return cls(points, np.full(3, float(goal[2])), float(goal[2]), gain)
        points, tangents = dubins_path(start, goal, radius) if curve == "dubins" else hermite_path(start, goal, stretch)
        return cls(points, tangents, float(goal[2]), gain)

    def _tensors(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        key = (like.dtype, like.device)
        if key not in self._cache:
            self._cache[key] = tuple(torch.as_tensor(a, dtype=like.dtype, device=like.device)
                                     for a in (self.points, self.tangents, self.remaining))
        return self._cache[key]

    def frame(self, xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """For object positions ``xy (..., 2)``, each shaped ``(...)``: the tangent ``tau`` of the nearest sample,
        the curve's length ``R`` from it to the goal, and the offset of ``xy`` from it along ``tau`` and across it
        (left positive) [rad, m, m, m]."""
        points, tangents, remaining = self._tensors(xy)
        flat = xy.reshape(-1, 2)
        nearest = torch.cdist(flat, points).argmin(dim=-1)
        tau = tangents[nearest]
        offset = flat - points[nearest]
        cos, sin = torch.cos(tau), torch.sin(tau)
        along = cos * offset[:, 0] + sin * offset[:, 1]
        lateral = cos * offset[:, 1] - sin * offset[:, 0]
        shape = xy.shape[:-1]
        return tau.reshape(shape), remaining[nearest].reshape(shape), along.reshape(shape), lateral.reshape(shape)

    def heading(self, xy: torch.Tensor) -> torch.Tensor:
        """The field's heading ``psi_ref`` [rad] at object positions ``xy (..., 2)``, shaped ``(...)``."""
        tau, _, _, lateral = self.frame(xy)
        return wrap_angle(tau - torch.atan(self.gain * lateral))

    def distance_to_go(self, xy: torch.Tensor) -> torch.Tensor:
        """``d(p)`` [m] at object positions ``xy (..., 2)`` (module docstring), shaped ``(...)``."""
        _, remaining, along, lateral = self.frame(xy)
        return torch.hypot(remaining - along, lateral)

    def yaw_error(self, heading: torch.Tensor) -> torch.Tensor:
        """``|wrap(heading - psi)|`` [rad], shaped like ``heading``."""
        return wrap_angle(heading - self.goal_yaw).abs()
