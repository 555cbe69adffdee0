"""Messages <-> mobipush values, for either ROS: each builder takes the node's :class:`~mobipush.ros.port.RosPort`
(it knows the message classes and the stamp type), each reader only the message.

Goals: ``goal_pose`` (``geometry_msgs/PoseStamped``, what RViz's and Foxglove's "2D Goal Pose" send) and
``push_goal`` (``geometry_msgs/PointStamped``); a goal in a frame other than ``world`` (or empty) is refused
(:class:`~mobipush.errors.InputError`), never guessed. Mocap poses come as ``PoseStamped``,
``PoseWithCovarianceStamped`` or ``nav_msgs/Odometry`` (:data:`POSE_TYPES`).
"""

from __future__ import annotations

import json
import math

import numpy as np

from mobipush.core.state import PushState
from mobipush.errors import InputError
from mobipush.ros.codec import PUSH_STATE_FIELDS, PUSH_STATE_LABEL, EstimatorHealth, decode_push_state, encode_push_state
from mobipush.ros.port import RosPort

WORLD_FRAMES = ("world", "")
"""Frames a goal may be given in (empty: the sender did not say, as ``rostopic pub`` leaves it)."""

POSE_TYPES = {"pose": "geometry_msgs/PoseStamped", "pose_covariance": "geometry_msgs/PoseWithCovarianceStamped",
              "odometry": "nav_msgs/Odometry"}
"""The mocap message a state estimator reads, by its ``mocap_type`` parameter."""


def yaw_from_quaternion(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def set_yaw(q, yaw: float) -> None:
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def header(port: RosPort, msg, stamp: float, frame: str) -> None:
    msg.header.stamp = port.stamp(stamp)
    msg.header.frame_id = frame


# ------------------------------------------------------------------ poses and commands
def pose_of(port: RosPort, msg) -> tuple[float, np.ndarray]:
    """``(stamp [s], [x, y, yaw])`` of a ``PoseStamped``, ``PoseWithCovarianceStamped`` or ``Odometry``."""
    pose = msg.pose.pose if hasattr(msg.pose, "pose") else msg.pose
    p = pose.position
    return port.seconds(msg.header.stamp), np.array([p.x, p.y, yaw_from_quaternion(pose.orientation)])


def pose_msg(port: RosPort, stamp: float, pose, frame: str = "world", msg_type: str = "geometry_msgs/PoseStamped"):
    """A mocap-style pose message of ``pose (3,)`` ``[x, y, yaw]``."""
    msg = port.msg(msg_type)()
    header(port, msg, stamp, frame)
    target = msg.pose.pose if hasattr(msg.pose, "pose") else msg.pose
    target.position.x, target.position.y = float(pose[0]), float(pose[1])
    set_yaw(target.orientation, float(pose[2]))
    return msg


def twist_msg(port: RosPort, command, stamped: bool = False, stamp: float = 0.0, frame: str = "base_link"):
    """``geometry_msgs/Twist`` (or ``TwistStamped``) of ``command (2,)`` ``[v, omega]``."""
    if stamped:
        msg = port.msg("geometry_msgs/TwistStamped")()
        header(port, msg, stamp, frame)
        twist = msg.twist
    else:
        msg = twist = port.msg("geometry_msgs/Twist")()
    twist.linear.x, twist.angular.z = float(command[0]), float(command[1])
    return msg


def command_of(msg) -> np.ndarray:
    """``[v, omega]`` of a ``Twist`` or ``TwistStamped``."""
    twist = getattr(msg, "twist", msg)
    return np.array([twist.linear.x, twist.angular.z])


def checked_frame(frame: str, what: str) -> None:
    if frame not in WORLD_FRAMES:
        raise InputError(f"{what} is in frame {frame!r}; send it in 'world' (no transform is guessed)")


def goal_of_pose(msg) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of a ``goal_pose``; another frame than ``world`` raises :class:`InputError`."""
    checked_frame(msg.header.frame_id, "goal_pose")
    p = msg.pose.position
    return float(p.x), float(p.y), yaw_from_quaternion(msg.pose.orientation)


def goal_of_point(msg) -> tuple[float, float]:
    """``(x, y)`` of a ``push_goal``; another frame than ``world`` raises :class:`InputError`."""
    checked_frame(msg.header.frame_id, "push_goal")
    return float(msg.point.x), float(msg.point.y)


def point_msg(port: RosPort, stamp: float, xy, frame: str = "world"):
    msg = port.msg("geometry_msgs/PointStamped")()
    header(port, msg, stamp, frame)
    msg.point.x, msg.point.y = float(xy[0]), float(xy[1])
    return msg


# ------------------------------------------------------------------ states
def push_state_msg(port: RosPort, state: PushState, health: EstimatorHealth):
    msg = port.msg("std_msgs/Float64MultiArray")()
    dim = port.msg("std_msgs/MultiArrayDimension")()
    dim.label, dim.size, dim.stride = PUSH_STATE_LABEL, len(PUSH_STATE_FIELDS), 1
    msg.layout.dim = [dim]
    msg.data = [float(v) for v in encode_push_state(state, health)]
    return msg


def push_state_of(msg) -> tuple[PushState, EstimatorHealth]:
    label = msg.layout.dim[0].label if msg.layout.dim else ""
    return decode_push_state(list(msg.data), label)


# ------------------------------------------------------------------ paths, grids, scans, text
def path_msg(port: RosPort, points, stamp: float, frame: str = "world"):
    """A ``nav_msgs/Path`` through ``points (N, 2)``."""
    msg = port.msg("nav_msgs/Path")()
    header(port, msg, stamp, frame)
    msg.poses = [pose_msg(port, stamp, (x, y, 0.0), frame) for x, y in np.asarray(points, dtype=float).reshape(-1, 2)]
    return msg


def grid_msg(port: RosPort, values, grid, stamp: float, frame: str = "world"):
    """A ``nav_msgs/OccupancyGrid`` of ``values (rows, cols)`` int8 on ``grid`` (a :class:`GridSpec`)."""
    msg = port.msg("nav_msgs/OccupancyGrid")()
    header(port, msg, stamp, frame)
    msg.info.resolution = float(grid.resolution)
    msg.info.height, msg.info.width = int(grid.shape[0]), int(grid.shape[1])
    msg.info.origin.position.x, msg.info.origin.position.y = float(grid.origin[0]), float(grid.origin[1])
    msg.info.origin.orientation.w = 1.0
    msg.data = np.asarray(values, dtype=np.int8).reshape(-1).tolist()
    return msg


def grid_of(msg):
    """``(values (rows * cols,), GridSpec)`` of an unrotated ``OccupancyGrid``."""
    from mobipush.planning.grid import GridSpec

    if abs(yaw_from_quaternion(msg.info.origin.orientation)) > 1e-6:
        raise InputError("occupancy grids with a rotated origin are not supported; publish the map axis-aligned")
    grid = GridSpec((msg.info.origin.position.x, msg.info.origin.position.y), float(msg.info.resolution),
                    (int(msg.info.height), int(msg.info.width)))
    return np.asarray(msg.data, dtype=np.int16), grid


def scan_msg(port: RosPort, stamp: float, angles, ranges, max_range: float, frame: str = "base_link"):
    msg = port.msg("sensor_msgs/LaserScan")()
    header(port, msg, stamp, frame)
    msg.angle_min, msg.angle_max = float(angles[0]), float(angles[-1])
    msg.angle_increment = float(angles[1] - angles[0]) if len(angles) > 1 else 0.0
    msg.range_min, msg.range_max = 0.05, float(max_range)
    msg.ranges = [float(r) for r in ranges]
    return msg


def json_msg(port: RosPort, payload: dict):
    msg = port.msg("std_msgs/String")()
    msg.data = json.dumps(payload, sort_keys=True, default=float)
    return msg


# ------------------------------------------------------------------ parameters
def goal_param(value) -> tuple[float, float] | None:
    """A goal parameter: ``[x, y]``, ``"x,y"`` or empty (none)."""
    if value in (None, "", []):
        return None
    parts = value.split(",") if isinstance(value, str) else value
    try:
        goal = tuple(float(v) for v in parts)
    except (TypeError, ValueError):
        raise InputError(f"goal parameter {value!r} is not X,Y") from None
    if len(goal) != 2 or not all(math.isfinite(v) for v in goal):
        raise InputError(f"goal parameter {value!r} is not two finite numbers")
    return goal[0], goal[1]
