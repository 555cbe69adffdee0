"""Preprocessing of recorded episodes (thesis section 3.3.2), for simulated and real data alike.

* :func:`contact_mask`: the contact filter of eq 3.16-3.17.
* :func:`spike_mask`: drops physically impossible velocity spikes.
* :func:`finite_difference_velocities` and :func:`ukf_velocities`: object and robot velocities from
  (noisy) poses, as motion-capture recordings need.
* :func:`transitions`: consecutive row pairs of one episode where both rows pass the filters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mobipush.data.pose_filter import PoseFilter, PoseFilterConfig, PoseKalmanFilter
from mobipush.errors import InputError
from mobipush.geometry import point_in_frame, point_to_world
from mobipush.spec.objects import ObjectSpec
from mobipush.spec.robot import RobotGeometry


@dataclass(frozen=True)
class ContactFilter:
    """Eq 3.16-3.17: ``d_ro < contact_distance + epsilon`` and ``|R y_o| < bumper_width / 2 + epsilon``.

    Args:
        contact_distance: robot-object centre distance at centred contact [m]; the thesis writes
            ``L_husky / 2 + W_box / 2``, with our round bumper that is ``r_bumper + W_box / 2`` (0.66 m); in general
            the bumper's reach plus the object's half depth (:meth:`for_robot`).
        bumper_width: W_bumper, the usable bumper width [m] (0.574 m, the round bumper's chord).
        epsilon: the slack of both conditions [m]. Off-centre contacts sit further away
            (0.70 m at the face's end for the thesis box), so the default leaves room for them.
    """

    contact_distance: float = 0.66
    bumper_width: float = 0.5736
    epsilon: float = 0.08

    def __post_init__(self) -> None:
        if not (self.contact_distance > 0 and self.bumper_width > 0 and self.epsilon >= 0):
            raise InputError(f"contact filter values must be positive, got {self}")

    @classmethod
    def for_robot(cls, geometry: RobotGeometry, spec: ObjectSpec, epsilon: float = 0.08) -> ContactFilter:
        """Eq 3.16-3.17 for this robot's bumper and this object."""
        return cls(contact_distance=geometry.bumper_reach + spec.half_depth, bumper_width=geometry.bumper_width,
                   epsilon=epsilon)


def contact_mask(robot: np.ndarray, obj: np.ndarray, flt: ContactFilter | None = None) -> np.ndarray:
    """Rows ``(N,)`` where robot ``(N, 5)`` and object ``(N, 6)`` are in contact by eq 3.16-3.17."""
    flt = flt or ContactFilter()
    distance = np.hypot(obj[:, 0] - robot[:, 0], obj[:, 1] - robot[:, 1])
    lateral = point_in_frame(obj[:, 0:2], robot[:, 0:2], robot[:, 2])[:, 1]
    return (distance < flt.contact_distance + flt.epsilon) & (np.abs(lateral) < 0.5 * flt.bumper_width + flt.epsilon)


@dataclass(frozen=True)
class BumperContact:
    """The bumper-object contact of one pose pair, from geometry alone (what a lab without a contact sensor knows).

    Attributes:
        in_contact: the gap is at most the contact gap and the nearest bumper point is on the usable arc.
        gap: distance from the bumper circle to the object's footprint [m] (negative: overlapping).
        angle: direction of the object's nearest point seen from the robot centre, in R [rad].
    """

    in_contact: bool
    gap: float
    angle: float


def bumper_contact(robot: np.ndarray, obj: np.ndarray, spec: ObjectSpec, geometry: RobotGeometry | None = None,
                   contact_gap: float = 0.05) -> BumperContact:
    """Contact of the robot's bumper with the object's footprint (box rectangle or cylinder circle) for robot
    ``(>=3,)`` and object ``(>=3,)`` poses in W: the simulator's contact flag (``PushState.in_contact``) from poses
    alone.

    A round bumper (``geometry.bumper_radius`` about the robot centre, usable within ``+-geometry.bumper_arc``):
    the gap is the footprint's distance from the robot centre less the radius, the angle that of its nearest point.
    A flat one (a plate ``geometry.plate_width`` wide, ``geometry.bumper_reach`` ahead of the centre): the gap is
    how far the plate would move straight ahead to touch the part of the footprint in front of it, the angle that
    of the point it would touch; a footprint beside the plate gives its distance to the plate and no contact.
    """
    geometry = geometry or RobotGeometry()
    if geometry.bumper == "flat":
        return _flat_bumper_contact(robot, obj, spec, geometry, contact_gap)
    centre = np.asarray(robot[0:2], dtype=float)
    distance, nearest = _footprint_distance(centre, obj, spec)
    gap = distance - geometry.bumper_radius
    towards = point_in_frame(nearest, centre, robot[2])
    angle = float(np.arctan2(towards[1], towards[0]))
    return BumperContact(bool(gap <= contact_gap and abs(angle) <= geometry.bumper_arc), float(gap), angle)


def _footprint_distance(point: np.ndarray, obj: np.ndarray, spec: ObjectSpec) -> tuple[float, np.ndarray]:
    """Signed distance from ``point (2,)`` in W to the object's footprint (negative inside) and its nearest point."""
    o = np.asarray(obj[0:2], dtype=float)
    if spec.kind == "cylinder":
        offset = o - point
        norm = float(np.hypot(*offset))
        return norm - spec.radius, point + offset * (1.0 - spec.radius / max(norm, 1e-9))
    local = point_in_frame(point, o, obj[2])
    half = np.array([0.5 * spec.width, 0.5 * spec.length])
    clipped = np.clip(local, -half, half)
    outside = float(np.hypot(*(local - clipped)))
    distance = outside if outside > 0 else -float(np.min(half - np.abs(local)))
    return distance, point_to_world(clipped, o, obj[2])


def _flat_bumper_contact(robot, obj, spec: ObjectSpec, geometry: RobotGeometry, contact_gap: float) -> BumperContact:
    half, reach = 0.5 * geometry.plate_width, geometry.bumper_reach
    cx, cy = point_in_frame(np.asarray(obj[0:2], dtype=float), np.asarray(robot[0:2], dtype=float), robot[2])
    touch = None  # the footprint's rear-most point within the plate's strip |y| <= half, in R
    if spec.kind == "cylinder":
        beside = abs(cy) - half
        if beside <= 0:
            touch = (cx - spec.radius, cy)
        elif beside < spec.radius:
            touch = (cx - math.sqrt(spec.radius**2 - beside**2), math.copysign(half, cy))
    else:
        a = float(obj[2]) - float(robot[2])
        c, s = math.cos(a), math.sin(a)
        corners = [(cx + c * u - s * v, cy + s * u + c * v)
                   for u, v in ((-0.5 * spec.width, -0.5 * spec.length), (0.5 * spec.width, -0.5 * spec.length),
                                (0.5 * spec.width, 0.5 * spec.length), (-0.5 * spec.width, 0.5 * spec.length))]
        inside = _clip_to_strip(corners, half)
        if inside:  # the rear-most point; a face parallel to the plate touches at its middle
            rear = min(x for x, _ in inside)
            ys = [y for x, y in inside if x <= rear + 1e-9]
            touch = (rear, 0.5 * (min(ys) + max(ys)))
    if touch is not None:
        return BumperContact(bool(touch[0] - reach <= contact_gap), float(touch[0] - reach),
                             float(math.atan2(touch[1], touch[0])))
    ends = [point_to_world(np.array([reach, y]), np.asarray(robot[0:2], dtype=float), robot[2]) for y in (-half, half)]
    distance, nearest = min((_footprint_distance(e, obj, spec) for e in ends), key=lambda d: d[0])
    towards = point_in_frame(nearest, np.asarray(robot[0:2], dtype=float), robot[2])
    return BumperContact(False, float(distance), float(math.atan2(towards[1], towards[0])))


def _clip_to_strip(polygon: list[tuple[float, float]], half: float) -> list[tuple[float, float]]:
    """The convex ``polygon``'s part with ``|y| <= half`` (Sutherland-Hodgman on the strip's two edges)."""
    for sign in (1.0, -1.0):
        kept: list[tuple[float, float]] = []
        for i, p in enumerate(polygon):
            q = polygon[i - 1]
            p_in, q_in = sign * p[1] <= half, sign * q[1] <= half
            if p_in != q_in:
                t = (sign * half - q[1]) / (p[1] - q[1])
                kept.append((q[0] + t * (p[0] - q[0]), sign * half))
            if p_in:
                kept.append(p)
        polygon = kept
        if not polygon:
            break
    return polygon


def spike_mask(robot: np.ndarray, obj: np.ndarray, max_speed: float = 2.0, max_turn_rate: float = 4.0) -> np.ndarray:
    """Rows ``(N,)`` whose robot and object speeds are physically possible (section 3.3.2).

    Args:
        max_speed: bound on linear speeds [m/s] (the base tops out at 1 m/s).
        max_turn_rate: bound on angular speeds [rad/s]; the thesis saw UKF outliers up to 20 rad/s.
    """
    obj_speed = np.hypot(obj[:, 3], obj[:, 4])
    return ((obj_speed < max_speed) & (np.abs(obj[:, 5]) < max_turn_rate)
            & (np.abs(robot[:, 3]) < max_speed) & (np.abs(robot[:, 4]) < max_turn_rate))


def finite_difference_velocities(poses: np.ndarray, dt: float) -> np.ndarray:
    """Velocities ``(N, 3)`` = ``[vx, vy, omega]`` in W from poses ``(N, 3)`` by central differences
    (one-sided at the ends), with the angle unwrapped."""
    if len(poses) < 2:
        return np.zeros((len(poses), 3))
    unwrapped = np.column_stack([poses[:, 0], poses[:, 1], np.unwrap(poses[:, 2])])
    return np.gradient(unwrapped, dt, axis=0)


def ukf_velocities(poses: np.ndarray, dt: float, position_std: float = 0.002, angle_std: float = 0.005,
                   accel_std: float = 0.2, angular_accel_std: float = 0.3) -> np.ndarray:
    """Velocities ``(N, 3)`` from noisy poses ``(N, 3)`` sampled every ``dt`` seconds, with the unscented
    Kalman filter of :class:`~mobipush.data.pose_filter.PoseFilter` (noise as in
    :class:`~mobipush.data.pose_filter.PoseFilterConfig`)."""
    if len(poses) == 0:
        return np.zeros((0, 3))
    config = PoseFilterConfig(position_std, angle_std, accel_std, angular_accel_std)
    flt = PoseFilter(poses[0], config, nominal_dt=dt)
    out = np.zeros((len(poses), 3))
    for i, z in enumerate(poses):
        if i:
            flt.predict(dt)
        flt.update(z)
        out[i] = flt.x[3:6]
    return out


def kalman_velocities(poses: np.ndarray, dt: float, position_std: float = 0.002, angle_std: float = 0.005,
                      accel_std: float = 0.2, angular_accel_std: float = 0.3) -> np.ndarray:
    """:func:`ukf_velocities`, 50-100x faster, for long recordings (``mobipush import-bag``).

    It runs :class:`~mobipush.data.pose_filter.PoseKalmanFilter`, the unscented filter in its linear form: the
    first pose sets the state, each later one is predicted to and fused; it agrees with :func:`ukf_velocities` to
    1e-10 (tested).

    Args:
        poses: ``(N, 3)`` ``x, y, theta`` every ``dt`` seconds.
    Returns:
        ``(N, 3)`` ``vx, vy, omega``.
    """
    poses = np.asarray(poses, dtype=float)
    out = np.zeros((len(poses), 3))
    if len(poses) == 0:
        return out
    flt = PoseKalmanFilter(poses[0], PoseFilterConfig(position_std, angle_std, accel_std, angular_accel_std))
    for i in range(1, len(poses)):
        flt.predict(dt)
        flt.update(poses[i])
        out[i] = flt.velocity
    return out


def transitions(episode_ids: np.ndarray, step: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(t, t+1)`` of consecutive rows of one episode where both rows are kept.

    Args:
        episode_ids, step: ``(N,)`` columns of the dataset, rows in episode-then-step order.
        keep: ``(N,)`` boolean mask of rows that passed the filters.

    Returns:
        ``current (P,)`` and ``following (P,)`` row indices.
    """
    same_episode = episode_ids[1:] == episode_ids[:-1]
    consecutive = step[1:] == step[:-1] + 1
    ok = same_episode & consecutive & keep[:-1] & keep[1:]
    current = np.nonzero(ok)[0]
    return current, current + 1
