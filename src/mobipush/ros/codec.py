"""The ``push_state`` message: a :class:`~mobipush.core.PushState` and the estimator's health as one flat array.

ROS 1 builds custom messages with catkin, which a pip-installed package does not have; ``push_state`` is a
``std_msgs/Float64MultiArray`` whose layout label names the fields (``PUSH_STATE_LABEL``), so any ROS tool
can read it and a mismatch of versions is detected rather than misread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from mobipush.core.state import PushState
from mobipush.errors import InputError

PUSH_STATE_FIELDS: tuple[str, ...] = (
    "time",
    "robot_x", "robot_y", "robot_theta", "robot_v", "robot_omega",
    "object_x", "object_y", "object_theta", "object_vx", "object_vy", "object_omega",
    "in_contact", "stale", "robot_age", "object_age", "outliers",
)
"""Field order of the array; ``time`` is the ROS time of the measurements the estimate rests on [s]."""

PUSH_STATE_LABEL = "mobipush/push_state/v1:" + ",".join(PUSH_STATE_FIELDS)


@dataclass(frozen=True)
class EstimatorHealth:
    """How trustworthy an estimate is.

    Attributes:
        stale: a body has not been seen for longer than the estimator's stale timeout.
        robot_age, object_age: seconds since each body's last accepted pose (inf: never seen).
        outliers: poses rejected so far (both bodies).
    """

    stale: bool = False
    robot_age: float = 0.0
    object_age: float = 0.0
    outliers: int = 0


def encode_push_state(state: PushState, health: EstimatorHealth) -> list[float]:
    """The message's ``data`` for ``state`` and ``health``."""
    return [float(state.time), *map(float, state.robot), *map(float, state.object), float(state.in_contact),
            float(health.stale), float(health.robot_age), float(health.object_age), float(health.outliers)]


def decode_push_state(data, label: str = PUSH_STATE_LABEL, goal=(0.0, 0.0)) -> tuple[PushState, EstimatorHealth]:
    """``(state, health)`` from a message's ``data`` and layout ``label``; InputError on a layout mismatch."""
    if label != PUSH_STATE_LABEL:
        raise InputError(f"push_state layout {label!r} is not {PUSH_STATE_LABEL!r} (a different mobipush version?)")
    values = np.asarray(data, dtype=float)
    if values.shape != (len(PUSH_STATE_FIELDS),):
        raise InputError(f"push_state has {values.size} values, expected {len(PUSH_STATE_FIELDS)}")
    state = PushState.from_poses(values[1:6], values[6:12], time=values[0], goal=goal)
    in_contact = bool(values[12] > 0.5) if math.isfinite(values[12]) else False
    state = replace(state, in_contact=in_contact)
    health = EstimatorHealth(stale=bool(values[13] > 0.5), robot_age=float(values[14]), object_age=float(values[15]),
                             outliers=int(values[16]) if math.isfinite(values[16]) else 0)
    return state, health
