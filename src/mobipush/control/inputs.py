"""Input checks shared by every controller's ``act(state, goal)``."""

from __future__ import annotations

import numpy as np

from mobipush.core.episode import checked_goal  # noqa: F401  (one goal check for harness and controllers)

BAD_STATE = "state is NaN, inf or malformed"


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
