"""Goals with a heading: the reference path a pose goal's angle critic follows.

A point goal's angle critic (C4, eq 4.11) asks the object to face the goal. For a pose goal ``(x_g, y_g, psi)``
the object must also arrive facing ``psi``, and a box pushed on its face only turns by being pushed along a curve,
so facing the goal is wrong wherever the goal is not straight ahead along ``psi``. The guide is a curve from the
object's pose when the goal was set to the goal pose, a cubic Hermite spline (Bartels, Beatty and Barsky, 1987)
whose end tangents are the object's heading and ``psi``, each of length ``stretch * |goal - start|``. At a point
``p`` the heading the object should have is that of a vector field that leads onto the curve (Nelson, Barber,
McLain and Beard, 2007, for straight lines):

    psi_ref(p) = tau(q) - atan(gain * e(p)),

with ``q`` the curve's nearest sample to ``p``, ``tau(q)`` its tangent direction there and ``e(p)`` the signed lateral
offset of ``p`` from the curve (left positive): on the curve ``psi_ref = tau``, at the goal ``psi``; off it the field
turns towards it, at most 90 degrees. Only the nearest-sample lookup runs per rollout state: ``(..., 2)`` against
``(N, 2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.interpolate import CubicHermiteSpline

from mobipush.errors import InputError
from mobipush.geometry import wrap_angle

GUIDE_SAMPLES = 96
"""Samples along the guide curve (about 6 cm apart for the farthest thesis goal)."""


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

    @classmethod
    def between(cls, start, goal, gain: float = 1.0, stretch: float = 1.0, samples: int = GUIDE_SAMPLES) -> PoseGuide:
        """The guide from the object pose ``start (x, y, theta)`` to the goal pose ``goal (x, y, psi)`` [m, rad]."""
        start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
        if start.shape != (3,) or goal.shape != (3,) or not (np.all(np.isfinite(start)) and np.all(np.isfinite(goal))):
            raise InputError(f"a pose guide needs finite (x, y, yaw) start and goal, got {start.tolist()}, "
                             f"{goal.tolist()}")
        if not (math.isfinite(gain) and gain > 0 and math.isfinite(stretch) and stretch > 0 and samples >= 2):
            raise InputError(f"pose guide gain={gain}, stretch={stretch} must be positive, samples={samples} >= 2")
        length = float(np.hypot(*(goal[0:2] - start[0:2])))
        if length < 1e-6:  # on the goal already: a stub along psi, so the field is psi there
            points = goal[None, 0:2] + np.outer(np.linspace(-0.1, 0.0, samples), [math.cos(goal[2]), math.sin(goal[2])])
            return cls(points, np.full(samples, float(goal[2])), float(goal[2]), gain)
        lever = stretch * length
        ends = np.stack([start[0:2], goal[0:2]])
        slopes = lever * np.array([[math.cos(start[2]), math.sin(start[2])], [math.cos(goal[2]), math.sin(goal[2])]])
        curve = CubicHermiteSpline([0.0, 1.0], ends, slopes, axis=0)
        s = np.linspace(0.0, 1.0, samples)
        velocity = curve.derivative()(s)
        return cls(curve(s), np.arctan2(velocity[:, 1], velocity[:, 0]), float(goal[2]), gain)

    def _tensors(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        key = (like.dtype, like.device)
        if key not in self._cache:
            self._cache[key] = (torch.as_tensor(self.points, dtype=like.dtype, device=like.device),
                                torch.as_tensor(self.tangents, dtype=like.dtype, device=like.device))
        return self._cache[key]

    def heading(self, xy: torch.Tensor) -> torch.Tensor:
        """The field's heading ``psi_ref`` [rad] at object positions ``xy (..., 2)``, shaped ``(...)``."""
        points, tangents = self._tensors(xy)
        flat = xy.reshape(-1, 2)
        nearest = torch.cdist(flat, points).argmin(dim=-1)
        tau = tangents[nearest]
        offset = flat - points[nearest]
        lateral = torch.cos(tau) * offset[:, 1] - torch.sin(tau) * offset[:, 0]  # left of the curve: positive
        return wrap_angle(tau - torch.atan(self.gain * lateral)).reshape(xy.shape[:-1])

    def yaw_error(self, heading: torch.Tensor) -> torch.Tensor:
        """``|wrap(heading - psi)|`` [rad], shaped like ``heading``."""
        return wrap_angle(heading - self.goal_yaw).abs()
