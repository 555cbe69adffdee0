"""Input checks shared by every controller's ``act(state, goal)``: one safety gate for bad and stale states."""

from __future__ import annotations

import math
import warnings

import numpy as np

from mobipush.core.protocols import Diagnostics

BAD_STATE = "state is NaN, inf or malformed"
STALE_AGE = 0.5
"""A state whose poses are older than this is stale: every controller answers it with zero [s]."""


def state_arrays(state) -> tuple[np.ndarray, np.ndarray] | None:
    """``(robot (5,), object (6,))`` as float arrays, or None when either is NaN, inf or misshapen.

    A bad state is a sensor glitch: controllers answer it with a zero command and a warning, not an error.
    """
    try:
        robot, obj = np.asarray(state.robot, dtype=float), np.asarray(state.object, dtype=float)
    except (AttributeError, TypeError, ValueError):
        return None
    if robot.shape != (5,) or obj.shape != (6,) or not (np.all(np.isfinite(robot)) and np.all(np.isfinite(obj))):
        return None
    return robot, obj


def state_age(state) -> float:
    """The state's ``age`` [s] (0 when it has none; ``inf`` when it is not a finite number, which is stale)."""
    age = getattr(state, "age", 0.0)
    try:
        age = float(age)
    except (TypeError, ValueError):
        return math.inf
    return age if math.isfinite(age) else math.inf


class SafetyGate:
    """The checks a controller runs before it acts: a NaN, inf or malformed state, or one older than
    ``stale_timeout`` (its ``age``), gives a zero command, sets ``diagnostics.warning`` and warns once per kind
    (bad, stale) until :meth:`reset`.

    Args:
        owner: the controller's name in the warning.
        stale_timeout: [s].
    """

    def __init__(self, owner: str, stale_timeout: float = STALE_AGE):
        self.owner, self.stale_timeout = owner, stale_timeout
        self._warned: set[str] = set()

    def reset(self) -> None:
        """A new episode: warn again."""
        self._warned.clear()

    def check(self, state, diagnostics: Diagnostics) -> tuple[np.ndarray, np.ndarray] | None:
        """``(robot, object)`` arrays of a usable state, or None after recording why it is not."""
        arrays = state_arrays(state)
        if arrays is None:
            self.stop("bad", BAD_STATE, diagnostics)
            return None
        age = state_age(state)
        if age > self.stale_timeout:
            self.stop("stale", f"state is stale ({age:.2f} s old, the limit is {self.stale_timeout:g} s)", diagnostics)
            return None
        return arrays

    def stop(self, kind: str, reason: str, diagnostics: Diagnostics) -> np.ndarray:
        """Record a safety stop of ``kind`` for ``reason`` (warn the first time) and return the zero command."""
        diagnostics.warning = reason
        diagnostics.done = False
        if kind not in self._warned:
            self._warned.add(kind)
            warnings.warn(f"{self.owner}: {reason}; commanding zero velocity", RuntimeWarning, stacklevel=3)
        return np.zeros(2)
