"""Frames and transforms (thesis eq 3.10-3.14) for numpy arrays and torch tensors alike.

Frames: ``W`` world, ``R`` robot, ``O`` object. Every function is batched over any leading
dimensions ``(...)`` and returns the same array type it was given (numpy in, numpy out; torch in,
torch out, on the input's device and dtype).

State layouts (design.md section 1):

* robot ``x_r = [x, y, theta, v, omega]`` with shape ``(..., 5)``
* object ``x_o = [x, y, theta, vx, vy, omega]`` with shape ``(..., 6)``, velocities in W
* command ``u = [v, omega]`` with shape ``(..., 2)``
"""

from __future__ import annotations

import math
from typing import Any, TypeVar

import numpy as np
import torch

Array = TypeVar("Array", np.ndarray, torch.Tensor)

ROBOT_DIM = 5
OBJECT_DIM = 6
COMMAND_DIM = 2


def _is_torch(x: Any) -> bool:
    return isinstance(x, torch.Tensor)


def _stack(parts: list, like: Any) -> Any:
    if _is_torch(like):
        return torch.stack(parts, dim=-1)
    return np.stack(parts, axis=-1)


def _sincos(angle: Any) -> tuple[Any, Any]:
    if _is_torch(angle):
        return torch.sin(angle), torch.cos(angle)
    return np.sin(angle), np.cos(angle)


def wrap_angle(angle: Array) -> Array:
    """Wrap angles to (-pi, pi]. Works elementwise on floats, numpy arrays and torch tensors."""
    if _is_torch(angle):
        wrapped = torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi
        return torch.where(wrapped <= -math.pi, wrapped + 2.0 * math.pi, wrapped)
    wrapped = np.remainder(np.asarray(angle, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    wrapped = np.where(wrapped <= -np.pi, wrapped + 2.0 * np.pi, wrapped)
    return wrapped if np.ndim(angle) else float(wrapped)


def rotate(xy: Array, angle: Array) -> Array:
    """Rotate 2-D vectors ``xy (..., 2)`` by ``angle (...)`` (counter-clockwise): frame F -> W for F at ``angle``."""
    s, c = _sincos(angle)
    x, y = xy[..., 0], xy[..., 1]
    return _stack([c * x - s * y, s * x + c * y], xy)


def rotate_inverse(xy: Array, angle: Array) -> Array:
    """Express world vectors ``xy (..., 2)`` in a frame rotated by ``angle (...)``: W -> F."""
    s, c = _sincos(angle)
    x, y = xy[..., 0], xy[..., 1]
    return _stack([c * x + s * y, -s * x + c * y], xy)


def robot_world_velocity(robot: Array) -> Array:
    """World-frame velocity ``[xdot, ydot] (..., 2)`` of a unicycle robot state ``(..., 5)``."""
    s, c = _sincos(robot[..., 2])
    v = robot[..., 3]
    return _stack([v * c, v * s], robot)


def robot_in_object_frame(robot: Array, obj: Array) -> Array:
    """Eq 3.10: the robot state seen from the object, ``(..., 6)``.

    Returns ``[x, y, theta, xdot, ydot, omega_r - omega_o]`` with position, heading and velocity of
    the robot expressed in the object frame.
    """
    theta_o = obj[..., 2]
    rel_pos = rotate_inverse(robot[..., 0:2] - obj[..., 0:2], theta_o)
    rel_vel = rotate_inverse(robot_world_velocity(robot), theta_o)
    rel_theta = wrap_angle(robot[..., 2] - theta_o)
    rel_omega = robot[..., 4] - obj[..., 5]
    return _stack(
        [rel_pos[..., 0], rel_pos[..., 1], rel_theta, rel_vel[..., 0], rel_vel[..., 1], rel_omega], robot
    )


def object_velocity_in_object_frame(obj: Array) -> Array:
    """Eq 3.11: ``[vx, vy, omega] (..., 3)`` of the object in its own frame."""
    vel = rotate_inverse(obj[..., 3:5], obj[..., 2])
    return _stack([vel[..., 0], vel[..., 1], obj[..., 5]], obj)


def command_in_object_frame(command: Array, robot_theta: Array, object_theta: Array) -> Array:
    """Eq 3.12 for velocity commands: ``u = [v, omega] (..., 2)`` -> ``[vx, vy, omega] (..., 3)`` in O.

    The thesis learns with velocity commands (section 3.2.2); the commanded forward speed points along
    the robot heading, so its object-frame components are ``v * [cos, sin](theta_r - theta_o)``.
    """
    s, c = _sincos(robot_theta - object_theta)
    v = command[..., 0]
    return _stack([v * c, v * s, command[..., 1]], command)


def acceleration_in_object_frame(accel_xy: Array, angular_accel: Array, object_theta: Array) -> Array:
    """Eq 3.12 as written: world accelerations ``(..., 2)`` and ``xi (...)`` -> ``(..., 3)`` in O."""
    a = rotate_inverse(accel_xy, object_theta)
    return _stack([a[..., 0], a[..., 1], angular_accel], accel_xy)


def object_delta_to_world(delta_o: Array, object_theta: Array) -> Array:
    """Eq 3.14: a predicted object-state change ``(..., 6)`` from the object frame at time t to W.

    ``delta_o = [dx, dy, dtheta, dvx, dvy, domega]`` in O; position and velocity parts rotate with
    ``object_theta (...)``, the angular parts are frame independent.
    """
    dpos = rotate(delta_o[..., 0:2], object_theta)
    dvel = rotate(delta_o[..., 3:5], object_theta)
    return _stack(
        [dpos[..., 0], dpos[..., 1], delta_o[..., 2], dvel[..., 0], dvel[..., 1], delta_o[..., 5]], delta_o
    )


def object_delta_to_object_frame(delta_w: Array, object_theta: Array) -> Array:
    """Inverse of :func:`object_delta_to_world`: a world-frame change ``(..., 6)`` into O at time t."""
    dpos = rotate_inverse(delta_w[..., 0:2], object_theta)
    dvel = rotate_inverse(delta_w[..., 3:5], object_theta)
    return _stack(
        [dpos[..., 0], dpos[..., 1], delta_w[..., 2], dvel[..., 0], dvel[..., 1], delta_w[..., 5]], delta_w
    )


def apply_object_delta(obj: Array, delta_o: Array) -> Array:
    """Eq 3.15: ``x_o(t+1) = x_o(t) + W delta``, with the angle wrapped. Shapes ``(..., 6)``."""
    nxt = obj + object_delta_to_world(delta_o, obj[..., 2])
    theta = wrap_angle(nxt[..., 2])
    if _is_torch(nxt):
        return torch.cat([nxt[..., 0:2], theta.unsqueeze(-1), nxt[..., 3:]], dim=-1)
    nxt = np.array(nxt, dtype=float, copy=True)
    nxt[..., 2] = theta
    return nxt


def point_in_frame(point_xy: Array, frame_xy: Array, frame_theta: Array) -> Array:
    """World points ``(..., 2)`` expressed in a frame at ``frame_xy (..., 2)``, ``frame_theta (...)``."""
    return rotate_inverse(point_xy - frame_xy, frame_theta)


def point_to_world(local_xy: Array, frame_xy: Array, frame_theta: Array) -> Array:
    """Inverse of :func:`point_in_frame`."""
    return rotate(local_xy, frame_theta) + frame_xy
