"""The SAC observation (thesis Table 4.1) and action mapping, shared by the environment and the policy.

The env trains on these and :class:`mobipush.control.sac.SACPushing` acts with them on a plain
:class:`~mobipush.world.PushState`, so a policy sees the same 16 numbers in simulation and on the robot.
"""

from __future__ import annotations

import math

import numpy as np

from mobipush.geometry import (
    command_in_object_frame,
    object_velocity_in_object_frame,
    robot_in_object_frame,
    rotate_inverse,
    wrap_angle,
)
from mobipush.spec.robot import LimitProfile

OBSERVATION_SIZE = 16
OBSERVATION_BOUND = 100.0
"""Observations are clipped to +-this; real values stay far inside it."""


def push_observation(robot: np.ndarray, obj: np.ndarray, goal: np.ndarray, previous_command: np.ndarray,
                     start_distance: float) -> np.ndarray:
    """Table 4.1: the 16 observation values, in the object frame, float32 ``(16,)``.

    ``[O x_r (6), O v_o (3), O u_{t-1} (3), O d_g / d_0 (2), theta_g (1), theta_g - theta_o (1)]``

    Args:
        robot: ``[x, y, theta, v, omega]`` (5,) in W.
        obj: ``[x, y, theta, vx, vy, omega]`` (6,) in W.
        goal: ``(x, y)`` in W.
        previous_command: the last command ``[v, omega]``.
        start_distance: the object-goal distance at the start of the episode [m].
    """
    to_goal = np.asarray(goal, dtype=float) - obj[0:2]
    theta_goal = math.atan2(to_goal[1], to_goal[0])
    obs = np.concatenate([
        robot_in_object_frame(robot, obj),
        object_velocity_in_object_frame(obj),
        command_in_object_frame(np.asarray(previous_command, dtype=float), robot[2], obj[2]),
        rotate_inverse(to_goal, obj[2]) / max(start_distance, 1e-6),
        [theta_goal, wrap_angle(theta_goal - obj[2])],
    ])
    return np.clip(obs, -OBSERVATION_BOUND, OBSERVATION_BOUND).astype(np.float32)


def acceleration_command(previous_command: np.ndarray, action: np.ndarray, limits: LimitProfile,
                         dt: float) -> np.ndarray:
    """Section 4.2.2: an action in [-1, 1]^2 scales the acceleration bounds; the velocity is clipped.

    Returns the new command ``previous + a * accel_bounds * dt``, clipped to the velocity bounds, (2,).
    """
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    return limits.clip_command(np.asarray(previous_command, dtype=float) + a * limits.accel_bounds * dt)


def velocity_command(action: np.ndarray, limits: LimitProfile) -> np.ndarray:
    """An action in [-1, 1]^2 mapped affinely onto the velocity bounds, (2,)."""
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    low, high = limits.command_low, limits.command_high
    return low + 0.5 * (a + 1.0) * (high - low)
