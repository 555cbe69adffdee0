"""Smooth random commands for data collection: coloured (Ornstein-Uhlenbeck) noise inside the limits."""

from __future__ import annotations

import math

import numpy as np

from mobipush.control.shell import ControllerShell, limits_record
from mobipush.core.state import CONTROL_PERIOD, PushState
from mobipush.errors import InputError
from mobipush.spec.robot import LimitProfile


class SmoothRandomController(ControllerShell):
    """An OU process per command dimension, mapped into the limits; a :class:`~mobipush.core.Controller`
    that ignores the goal.

    Args:
        limits: velocity bounds (a profile or its name).
        correlation_time: [s] of the noise.
        forward_bias: mean of v as a fraction of the range (the bumper only pushes forward).
        seed: of the noise, until ``reset(seed)``.
    """

    def __init__(self, limits: str | LimitProfile = "sim", correlation_time: float = 1.0, forward_bias: float = 0.6,
                 seed: int = 0):
        if not (correlation_time > 0 and 0 <= forward_bias <= 1):
            raise InputError("random policy: correlation_time must be > 0 and forward_bias in [0, 1]")
        super().__init__(limits, needs_goal=False)
        self.correlation_time = correlation_time
        self.decay = math.exp(-CONTROL_PERIOD / correlation_time)
        self.forward_bias = forward_bias
        self.reset(seed)

    def settings(self) -> dict:
        return {"random": {"limits": limits_record(self.limits_spec)}}

    def restart(self, seed: int | None = None) -> None:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._z = self._rng.normal(size=2)

    def decide(self, state: PushState, robot: np.ndarray, obj: np.ndarray, goal) -> np.ndarray:
        """The next random command (an unusable state gets zero and does not advance the noise, so collected data
        stay as they were)."""
        self._z = self.decay * self._z + math.sqrt(1 - self.decay**2) * self._rng.normal(size=2)
        lim = self.limits
        v_mid = lim.v_min + self.forward_bias * (lim.v_max - lim.v_min)
        v = v_mid + 0.5 * (lim.v_max - lim.v_min) * self._z[0]
        omega = 0.7 * lim.omega_max * self._z[1]
        return np.array([v, omega])
