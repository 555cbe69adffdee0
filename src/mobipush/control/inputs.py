"""Input checks shared by every controller's ``act(state, goal)``."""

from __future__ import annotations

import numpy as np

from mobipush.errors import InputError

BAD_STATE = "state is NaN, inf or malformed"


def checked_goal(goal) -> np.ndarray:
    """The goal as a float array ``(2,)``.

    Raises:
        InputError: the goal is not two finite numbers (a caller's mistake, not a sensor glitch).
    """
    arr = np.asarray(goal, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise InputError(f"goal must be two finite numbers, got {np.asarray(goal).tolist()}")
    return arr


def state_arrays(state) -> tuple[np.ndarray, np.ndarray] | None:
    """``(robot (5,), object (6,))`` as float arrays, or None when either is NaN, inf or misshapen.

    A bad state is a sensor glitch: controllers answer it with a zero command and a warning, not an error.
    """
    robot, obj = np.asarray(state.robot, dtype=float), np.asarray(state.object, dtype=float)
    if robot.shape != (5,) or obj.shape != (6,) or not (np.all(np.isfinite(robot)) and np.all(np.isfinite(obj))):
        return None
    return robot, obj
