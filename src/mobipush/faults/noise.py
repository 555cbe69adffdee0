"""Motion-capture noise on poses: one model for the simulated world's returned poses and the fault channel's."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mobipush.errors import InputError
from mobipush.geometry import wrap_angle


@dataclass(frozen=True)
class PoseNoise:
    """Gaussian noise on poses ``(x, y, theta, ...)``, modelling a motion-capture system.

    Args:
        position_std: [m] per axis.
        angle_std: [rad] (a fault's ``pose_noise=POS,DEG`` gives degrees: :meth:`from_degrees`).
    """

    position_std: float = 0.002
    angle_std: float = math.radians(0.5)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.position_std) and self.position_std >= 0):
            raise InputError(f"pose noise position_std={self.position_std} must be >= 0")
        if not (math.isfinite(self.angle_std) and self.angle_std >= 0):
            raise InputError(f"pose noise angle_std={self.angle_std} must be >= 0")

    @classmethod
    def from_degrees(cls, position_std: float, angle_std_deg: float) -> PoseNoise:
        """The noise of a fault's ``pose_noise = (position [m], angle [deg])``."""
        return cls(position_std, math.radians(angle_std_deg))

    def apply(self, rng: np.random.Generator, *poses: np.ndarray) -> None:
        """Add noise to each pose in place, in order: ``x, y`` by ``position_std``, ``theta`` by ``angle_std``
        (wrapped); three normal draws per pose from ``rng``."""
        for pose in poses:
            pose[0:2] += rng.normal(0.0, self.position_std, 2)
            pose[2] = wrap_angle(pose[2] + rng.normal(0.0, self.angle_std))
