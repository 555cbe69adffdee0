"""Message conversions and parameter reading shared by the nodes (the only rospy-aware helpers)."""

from __future__ import annotations

import json
import math

import numpy as np
import rospy
from geometry_msgs.msg import PoseStamped, Quaternion, Twist
from nav_msgs.msg import OccupancyGrid, Path
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from mobipush.core.state import PushState
from mobipush.errors import InputError
from mobipush.ros.codec import PUSH_STATE_FIELDS, PUSH_STATE_LABEL, EstimatorHealth, decode_push_state, encode_push_state

TOPICS = {
    "robot_pose": "/mocap_node/robot/pose", "object_pose": "/mocap_node/object/pose", "cmd_vel": "cmd_vel",
    "push_state": "push_state", "push_goal": "push_goal", "push_status": "push_status", "scan": "scan",
    "map": "map", "corridor": "corridor", "push_path": "push_path", "planned_path": "planned_path",
}
"""design.md section 7's names; remap them in the launch file (``<remap from=... to=...>``)."""


def yaw_from_quaternion(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_from_yaw(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def pose_of(msg: PoseStamped) -> tuple[float, np.ndarray]:
    """``(stamp [s], [x, y, yaw])`` of a mocap pose."""
    p = msg.pose.position
    return msg.header.stamp.to_sec(), np.array([p.x, p.y, yaw_from_quaternion(msg.pose.orientation)])


def pose_msg(stamp: float, pose, frame: str = "world") -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = rospy.Time.from_sec(stamp)
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y = float(pose[0]), float(pose[1])
    msg.pose.orientation = quaternion_from_yaw(float(pose[2]))
    return msg


def twist_msg(command) -> Twist:
    msg = Twist()
    msg.linear.x, msg.angular.z = float(command[0]), float(command[1])
    return msg


def command_of(msg: Twist) -> np.ndarray:
    return np.array([msg.linear.x, msg.angular.z])


def push_state_msg(state: PushState, health: EstimatorHealth) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=PUSH_STATE_LABEL, size=len(PUSH_STATE_FIELDS), stride=1)]
    msg.data = encode_push_state(state, health)
    return msg


def push_state_of(msg: Float64MultiArray) -> tuple[PushState, EstimatorHealth]:
    label = msg.layout.dim[0].label if msg.layout.dim else ""
    return decode_push_state(msg.data, label)


def path_msg(points, stamp: float, frame: str = "world") -> Path:
    """A ``nav_msgs/Path`` through ``points (N, 2)``."""
    msg = Path()
    msg.header.stamp = rospy.Time.from_sec(stamp)
    msg.header.frame_id = frame
    for x, y in np.asarray(points, dtype=float).reshape(-1, 2):
        msg.poses.append(pose_msg(stamp, (x, y, 0.0), frame))
    return msg


def grid_msg(values, grid, stamp: float, frame: str = "world") -> OccupancyGrid:
    """A ``nav_msgs/OccupancyGrid`` of ``values (rows, cols)`` int8 on ``grid`` (a :class:`GridSpec`)."""
    msg = OccupancyGrid()
    msg.header.stamp = rospy.Time.from_sec(stamp)
    msg.header.frame_id = frame
    msg.info.resolution = float(grid.resolution)
    msg.info.height, msg.info.width = int(grid.shape[0]), int(grid.shape[1])
    msg.info.origin.position.x, msg.info.origin.position.y = float(grid.origin[0]), float(grid.origin[1])
    msg.info.origin.orientation.w = 1.0
    msg.data = np.asarray(values, dtype=np.int8).reshape(-1).tolist()
    return msg


def grid_of(msg: OccupancyGrid):
    """``(values (rows * cols,), GridSpec)`` of an unrotated ``OccupancyGrid``."""
    from mobipush.planning.grid import GridSpec

    q = msg.info.origin.orientation
    if abs(yaw_from_quaternion(q)) > 1e-6:
        raise InputError("occupancy grids with a rotated origin are not supported; publish the map axis-aligned")
    grid = GridSpec((msg.info.origin.position.x, msg.info.origin.position.y), float(msg.info.resolution),
                    (int(msg.info.height), int(msg.info.width)))
    return np.asarray(msg.data, dtype=np.int16), grid


def json_msg(payload: dict) -> String:
    return String(data=json.dumps(payload, sort_keys=True, default=float))


def param(name: str, default, kind=None):
    """A private parameter (``~name``), converted to ``kind``; a bad value stops the node with its name."""
    value = rospy.get_param(f"~{name}", default)
    if kind is None or value is None:
        return value
    try:
        return kind(value)
    except (TypeError, ValueError) as err:
        raise InputError(f"parameter ~{name}={value!r}: {err}") from None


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
