"""``visualization_msgs/MarkerArray`` of a push for RViz and Foxglove: robot, bumper, object, goal and sampled
rollouts (the object's path along a few of the MPPI's samples, and along its plan)."""

from __future__ import annotations

import math

import numpy as np

from mobipush.core.protocols import PlansAhead
from mobipush.core.state import PushState
from mobipush.ros.messages import header, set_yaw
from mobipush.ros.port import RosPort
from mobipush.spec.objects import ObjectSpec
from mobipush.spec.robot import RobotGeometry

NAMESPACE = "mobipush"
MAX_ROLLOUTS = 20
"""Sampled rollouts drawn per plan (the lowest-cost ones)."""

_CUBE, _CYLINDER, _LINE_STRIP, _SPHERE = 1, 3, 4, 2  # visualization_msgs/Marker types


def _marker(port: RosPort, stamp: float, ident: int, kind: int, rgba, frame: str = "world"):
    m = port.msg("visualization_msgs/Marker")()
    header(port, m, stamp, frame)
    m.ns, m.id, m.type, m.action = NAMESPACE, ident, kind, 0
    m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in rgba)
    m.pose.orientation.w = 1.0
    return m


def _place(m, x: float, y: float, yaw: float, z: float, size) -> None:
    m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), float(z)
    set_yaw(m.pose.orientation, float(yaw))
    m.scale.x, m.scale.y, m.scale.z = (float(s) for s in size)


def _line(port: RosPort, stamp: float, ident: int, points: np.ndarray, rgba, width: float):
    m = _marker(port, stamp, ident, _LINE_STRIP, rgba)
    m.scale.x = float(width)
    point_type = port.msg("geometry_msgs/Point")
    m.points = [point_type(x=float(x), y=float(y), z=0.02) for x, y in points]
    return m


def push_markers(port: RosPort, stamp: float, state: PushState, goal, obj: ObjectSpec,
                 robot: RobotGeometry | None = None, plan: np.ndarray | None = None,
                 samples: np.ndarray | None = None):
    """The markers of one control step.

    Args:
        state: the state acted on; ``goal``: ``(2,)`` [m].
        obj: the object's shape (a box or a cylinder marker).
        plan: ``(T, 2)`` the object's planned path, or None.
        samples: ``(S, T, 2)`` the object's path along sampled rollouts, or None.
    """
    robot = robot or RobotGeometry()
    array = port.msg("visualization_msgs/MarkerArray")()
    rx, ry, ryaw = (float(v) for v in state.robot[0:3])
    back = robot.chassis_offset  # the chassis centre behind the bumper circle's centre
    base = _marker(port, stamp, 0, _CUBE, (0.9, 0.75, 0.1, 0.9))
    _place(base, rx - back * math.cos(ryaw), ry - back * math.sin(ryaw), ryaw, 0.15,
           (robot.length, robot.width, 0.3))
    bumper = _marker(port, stamp, 1, _CYLINDER, (0.2, 0.2, 0.2, 0.4))  # the bumper circle about the centre
    _place(bumper, rx, ry, 0.0, 0.01, (2 * robot.bumper_radius, 2 * robot.bumper_radius, 0.02))
    ox, oy, oyaw = (float(v) for v in state.object[0:3])
    if obj.kind == "cylinder":
        body = _marker(port, stamp, 2, _CYLINDER, (0.8, 0.3, 0.2, 0.9))
        _place(body, ox, oy, 0.0, 0.5 * obj.height, (2 * obj.radius, 2 * obj.radius, obj.height))
    else:
        body = _marker(port, stamp, 2, _CUBE, (0.8, 0.3, 0.2, 0.9))
        _place(body, ox, oy, oyaw, 0.5 * obj.height, (obj.width, obj.length, obj.height))
    target = _marker(port, stamp, 3, _SPHERE, (0.1, 0.8, 0.2, 0.9))
    _place(target, float(goal[0]), float(goal[1]), 0.0, 0.05, (0.2, 0.2, 0.1))
    markers = [base, bumper, body, target]
    if plan is not None and len(plan) > 1:
        markers.append(_line(port, stamp, 4, plan, (0.1, 0.3, 0.9, 1.0), 0.03))
    for i, path in enumerate([] if samples is None else samples[:MAX_ROLLOUTS]):
        markers.append(_line(port, stamp, 10 + i, path, (0.5, 0.5, 0.9, 0.35), 0.01))
    array.markers = markers
    return array


def sampled_object_paths(controller, count: int = MAX_ROLLOUTS) -> np.ndarray | None:
    """``(S, T, 2)`` the object's path along the ``count`` lowest-cost samples of an MPPI controller's last plan,
    or None for controllers without samples."""
    return controller.sampled_object_paths(count) if isinstance(controller, PlansAhead) else None
