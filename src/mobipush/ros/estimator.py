"""Motion-capture state estimation (thesis section 4.4.2): poses of robot and object -> a :class:`PushState`.

Each body has its own :class:`~mobipush.data.pose_filter.PoseKalmanFilter` (the offline preprocessing's UKF in
its linear form, equal to it to 1e-10 at ~20 us a pose instead of ~450 us), fed with every pose as it arrives
(~120 Hz). A pose that jumps further than the filter's prediction
allows is an outlier and dropped (a swapped marker, a reflection); a body not seen for ``stale_after``
seconds makes the estimate stale: it holds the last estimate and says so, and the controller's watchdog
stops the robot. After a long gap the filter restarts from the next pose rather than trusting a
prediction over the gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from mobipush.core.state import PushState
from mobipush.data.pose_filter import PoseFilterConfig, PoseKalmanFilter
from mobipush.data.preprocess import bumper_contact
from mobipush.errors import InputError
from mobipush.ros.codec import EstimatorHealth
from mobipush.spec.objects import parse_object_spec
from mobipush.spec.robots import parse_robot_spec

LIVE_POSE_FILTER = PoseFilterConfig(position_std=0.002, angle_std=math.radians(0.5), accel_std=1.0, angular_accel_std=1.0)
"""The live filter's noise: the simulated lab's mocap noise (2 mm, 0.5 deg) and, for poses at ~120 Hz rather than
10 Hz, a livelier process than the offline default (velocity errors against the exact simulated ones, seed 10 000,
a 6.4 s drive: robot v 0.014 m/s, object omega 0.071 rad/s, against 0.019 and 0.095 with the offline noise)."""


@dataclass(frozen=True)
class EstimatorConfig:
    """Args:
        pose_filter: the UKF's noise (its measurement noise should match the mocap's).
        stale_after: a body unseen this long makes the estimate stale [s].
        restart_after: a gap this long restarts the body's filter from the next pose [s].
        outlier_sigma: a pose further than this many predicted standard deviations is an outlier.
        max_jump: ... and so is one that moved further than this since the last accepted pose [m].
        obj: the pushed object's spec: its footprint decides the contact flag (:func:`bumper_contact`).
        robot: the robot's spec (:mod:`mobipush.spec.robots`): its bumper decides it too.
        contact_gap: a bumper gap up to this counts as contact [m] (the simulator's 0.05 m).
    """

    pose_filter: PoseFilterConfig = LIVE_POSE_FILTER
    stale_after: float = 0.25
    restart_after: float = 1.0
    outlier_sigma: float = 8.0
    max_jump: float = 0.25
    obj: str = "box"
    contact_gap: float = 0.05
    robot: str = "husky"

    def __post_init__(self) -> None:
        parse_object_spec(self.obj)
        parse_robot_spec(self.robot)
        for name in ("stale_after", "restart_after", "outlier_sigma", "max_jump"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"estimator {name}={value} must be positive")


class BodyTracker:
    """One rigid body's filter, its last accepted pose time and its rejected poses."""

    def __init__(self, config: EstimatorConfig):
        self.config = config
        self.filter: PoseKalmanFilter | None = None
        self.last_time = -math.inf
        self.last_pose = np.zeros(3)
        self.outliers = 0

    def measure(self, time: float, pose) -> bool:
        """Fuse ``pose (3,)`` taken at ``time``; False when it was rejected (non-finite, out of order, outlier)."""
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)) or not math.isfinite(time):
            self.outliers += 1
            return False
        gap = time - self.last_time
        if self.filter is None or gap > self.config.restart_after:
            self.filter = PoseKalmanFilter(pose, self.config.pose_filter)
            self.last_time, self.last_pose = time, pose
            return True
        if gap <= 0:
            return False  # a duplicate or a late message: nothing new
        jump = float(np.hypot(*(pose[0:2] - self.last_pose[0:2])))
        if jump > self.config.max_jump or not self.filter.gated_update(gap, pose, self.config.outlier_sigma):
            self.outliers += 1
            return False
        self.last_time, self.last_pose = time, pose
        return True

    def age(self, now: float) -> float:
        return now - self.last_time if self.filter is not None else math.inf


class MocapStateEstimator:
    """Robot and object states with velocities from their motion-capture poses.

    Example::

        est = MocapStateEstimator()
        est.robot_pose(t, (x, y, theta)); est.object_pose(t, (x, y, theta))    # as poses arrive
        state, health = est.estimate(now)                                       # at 10 Hz
    """

    def __init__(self, config: EstimatorConfig | None = None):
        self.config = config or EstimatorConfig()
        self.spec = parse_object_spec(self.config.obj)
        self.geometry = parse_robot_spec(self.config.robot).geometry
        self.robot = BodyTracker(self.config)
        self.object = BodyTracker(self.config)

    def robot_pose(self, time: float, pose) -> bool:
        return self.robot.measure(time, pose)

    def object_pose(self, time: float, pose) -> bool:
        return self.object.measure(time, pose)

    def estimate(self, now: float) -> tuple[PushState | None, EstimatorHealth]:
        """The latest state (None before both bodies were seen) and its health at time ``now``.

        The state's ``time`` is that of the older of the two bodies' last poses, so its age
        (``now - state.time``) is what a watchdog should check.
        """
        health = EstimatorHealth(
            stale=max(self.robot.age(now), self.object.age(now)) > self.config.stale_after,
            robot_age=self.robot.age(now), object_age=self.object.age(now),
            outliers=self.robot.outliers + self.object.outliers)
        if self.robot.filter is None or self.object.filter is None:
            return None, health
        r, o = self.robot.filter.x, self.object.filter.x
        theta = float(r[2])
        robot = np.array([r[0], r[1], theta, math.cos(theta) * r[3] + math.sin(theta) * r[4], r[5]])
        obj = np.array(o, dtype=float)
        contact = bumper_contact(robot, obj, self.spec, self.geometry, contact_gap=self.config.contact_gap)
        state = PushState.from_poses(robot, obj, time=min(self.robot.last_time, self.object.last_time))
        return replace(state, in_contact=contact.in_contact, contact_gap=contact.gap, contact_angle=contact.angle,
                       touching=contact.gap <= 1e-3, age=max(0.0, now - state.time)), health
