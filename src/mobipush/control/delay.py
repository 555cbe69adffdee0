"""How late the robot's base carries out a command, inferred from how its measured speed follows the commands sent.

A lab measures its base's actuation delay once (``PushingConfig.command_delay``); when it has not, the pushing MPPI
can infer it while it pushes (``PushingConfig.estimate_delay``): for each candidate delay of whole control periods,
the robot's speeds are replayed from the commands sent (each acting that many periods late, approached within the
acceleration bounds, as the base does) and compared with the speeds measured at the poses' times. The delay whose
replay fits best is taken once it fits clearly better than no delay, and kept while it fits as well as any.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from mobipush.core.state import CONTROL_PERIOD
from mobipush.spec.robot import LimitProfile


class ActuationDelayEstimator:
    """The base's actuation delay in whole control periods, from the commands sent and the speeds measured.

    Args:
        limits: the base's velocity and acceleration bounds (the replay's ramp).
        max_periods: the longest delay considered.
        window: periods of history kept.
        min_fit_gain: a delay is taken when its replay's squared error is below this fraction of the no-delay
            replay's (0.5: it fits at least twice as well).
        min_error: the candidates' replays must differ by more than this mean squared speed error [(m/s)^2];
            below it the speeds say nothing (a steady push fits every delay) and the estimate stays as it was.
        dt: the control period [s].
    """

    def __init__(self, limits: LimitProfile, max_periods: int = 5, window: int = 40, min_fit_gain: float = 0.5,
                 min_error: float = 1e-4, dt: float = CONTROL_PERIOD):
        self.limits, self.max_periods, self.dt = limits, int(max_periods), dt
        self.min_fit_gain, self.min_error = min_fit_gain, min_error
        self._commands: deque[tuple[int, np.ndarray]] = deque(maxlen=window + max_periods + 1)
        self._speeds: dict[int, np.ndarray] = {}
        self._window = window
        self.periods = 0

    def clear(self) -> None:
        """A new episode: forget the history (the estimate too)."""
        self._commands.clear()
        self._speeds.clear()
        self.periods = 0

    def _index(self, time: float) -> int:
        return int(round(time / self.dt))

    def sent(self, time: float, command) -> None:
        """The command ``(v, omega)`` sent at ``time`` [s]."""
        self._commands.append((self._index(time), np.asarray(command, dtype=float).copy()))

    def measured(self, time: float, v: float, omega: float) -> int:
        """The robot's measured ``v`` [m/s] and ``omega`` [rad/s] at the pose time ``time``; returns the estimate."""
        k = self._index(time)
        self._speeds[k] = np.array([v, omega], dtype=float)
        for old in [i for i in self._speeds if i < k - self._window]:
            del self._speeds[old]
        self.periods = self._estimate()
        return self.periods

    def replay_errors(self) -> np.ndarray:
        """Mean squared speed error ``(max_periods + 1,)`` of each candidate delay's replay (nan: too little data)."""
        errors = np.full(self.max_periods + 1, np.nan)
        if len(self._commands) < 2 or len(self._speeds) < 4:
            return errors
        commands = dict(self._commands)
        first = min(self._speeds)
        last = max(self._speeds)
        if first not in self._speeds:
            return errors
        scale = np.array([1.0, self.limits.v_max / max(self.limits.omega_max, 1e-9)])  # omega errors in m/s terms
        step = self.limits.accel_bounds * self.dt
        for lag in range(self.max_periods + 1):
            speed = self._speeds[first].copy()
            squared = []
            held = np.zeros(2)
            for k in range(first, last):
                sent_at = k - lag
                if sent_at in commands:
                    held = commands[sent_at]
                elif sent_at < min(commands):
                    held = np.zeros(2)
                speed = speed + np.clip(held - speed, -step, step)
                if k + 1 in self._speeds:
                    squared.append(float(np.sum(((speed - self._speeds[k + 1]) * scale) ** 2)))
            if squared:
                errors[lag] = float(np.mean(squared))
        return errors

    def _estimate(self) -> int:
        errors = self.replay_errors()
        if not np.all(np.isfinite(errors)) or float(np.max(errors) - np.min(errors)) <= self.min_error:
            return self.periods
        best = int(np.argmin(errors))
        if errors[self.periods] <= errors[best] + self.min_error:
            return self.periods  # the estimate still fits as well as any
        return best if errors[best] < self.min_fit_gain * errors[0] else 0
