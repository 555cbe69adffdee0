"""``state_estimator``: the two mocap poses -> ``push_state`` at 10 Hz (its logic:
:class:`~mobipush.ros.estimator.MocapStateEstimator`).

Subscribes the two mocap topics (sensor-data QoS on ROS 2) as ``geometry_msgs/PoseStamped``,
``PoseWithCovarianceStamped`` or ``nav_msgs/Odometry`` (parameter ``mocap_type``: ``pose``, ``pose_covariance`` or
``odometry``). Publishes ``push_state`` (std_msgs/Float64MultiArray, layout in :mod:`mobipush.ros.codec`) at
``rate`` Hz of ROS time while active, and its health as JSON on ``~health`` once a second. A state goes out as soon
as both bodies have a pose at or past its period's start (no wait for a timer's phase: the controller gets it one
transport after the mocap frame); when the poses stop, a timer publishes the held, stale-flagged estimate every
period instead. A managed node on ROS 2: poses are taken from ``configure`` on, states published only while active.
Parameters: ``rate`` (10), ``stale_after`` (0.25 s), ``position_std`` and ``angle_std`` (the mocap's noise),
``outlier_sigma``, ``max_jump``, ``obj``, ``mocap_type``.
"""

from __future__ import annotations

import threading
from dataclasses import asdict, replace

import numpy as np

from mobipush.errors import InputError
from mobipush.ros.estimator import LIVE_POSE_FILTER, EstimatorConfig, MocapStateEstimator
from mobipush.ros.messages import POSE_TYPES, json_msg, pose_of, push_state_msg
from mobipush.ros.port import TOPICS, NodeLogic


class StateEstimatorNode(NodeLogic):
    name = "state_estimator"
    managed = True

    def __init__(self, port):
        super().__init__(port)
        self.lock = threading.RLock()
        self.estimator: MocapStateEstimator | None = None
        self.ticks = 0
        self.next_due = -np.inf  # the period start the next state is for [s]
        self.published_at = -np.inf  # ROS time of the last state published [s]

    def configure(self) -> None:
        param = self.port.param
        flt = replace(LIVE_POSE_FILTER, position_std=param("position_std", LIVE_POSE_FILTER.position_std, float),
                      angle_std=param("angle_std", LIVE_POSE_FILTER.angle_std, float))
        config = EstimatorConfig(pose_filter=flt, stale_after=param("stale_after", 0.25, float),
                                 outlier_sigma=param("outlier_sigma", 8.0, float),
                                 max_jump=param("max_jump", 0.25, float), obj=param("obj", "box", str),
                                 robot=param("robot", "husky", str))
        mocap_type = param("mocap_type", "pose", str)
        if mocap_type not in POSE_TYPES:
            raise InputError(f"parameter mocap_type={mocap_type!r}: one of {', '.join(POSE_TYPES)}")
        self.estimator = MocapStateEstimator(config)
        self.state_pub = self.port.publisher(TOPICS["push_state"], "std_msgs/Float64MultiArray", "reliable", 10)
        self.health_pub = self.port.publisher("~health", "std_msgs/String", "latched", 2)
        self.port.subscribe(TOPICS["robot_pose"], POSE_TYPES[mocap_type], self.on_robot, "sensor", 50)
        self.port.subscribe(TOPICS["object_pose"], POSE_TYPES[mocap_type], self.on_object, "sensor", 50)
        self.period = 1.0 / param("rate", 10.0, float)
        self.port.timer(self.period, self.on_tick)

    def cleanup(self) -> None:
        with self.lock:
            self.estimator = None

    def on_robot(self, msg) -> None:
        with self.lock:
            if self.estimator is not None:
                self.estimator.robot_pose(*pose_of(self.port, msg))
                self.publish_if_due()

    def on_object(self, msg) -> None:
        with self.lock:
            if self.estimator is not None:
                self.estimator.object_pose(*pose_of(self.port, msg))
                self.publish_if_due()

    def publish_if_due(self) -> None:
        """A state as soon as both bodies' poses reach the next period's start."""
        est = self.estimator
        newest = min(est.robot.last_time, est.object.last_time)
        if not self.active or newest < self.next_due - 1e-6:
            return
        self.publish(newest)
        self.next_due = (np.floor(newest / self.period + 1e-6) + 1.0) * self.period

    def publish(self, now: float) -> None:
        state, health = self.estimator.estimate(now)
        if state is not None:
            self.state_pub.publish(push_state_msg(self.port, state, health))
            self.published_at = self.port.now()

    def on_tick(self) -> None:
        with self.lock:
            if not self.active or self.estimator is None:
                return
            now = self.port.now()
            if now - self.published_at > 1.5 * self.period - 1e-6:  # no poses: the held estimate, flagged stale
                self.publish(now)
        self.ticks += 1
        if self.ticks % 10 == 0:
            with self.lock:
                state, health = self.estimator.estimate(self.port.now())
            self.health_pub.publish(json_msg(self.port, {"published": state is not None, **asdict(health)}))

