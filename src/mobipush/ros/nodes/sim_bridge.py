"""``sim_bridge``: the simulated lab (:class:`~mobipush.ros.sim_lab.SimulatedLab`) on the lab's topics.

Subscribes ``cmd_vel`` (``geometry_msgs/Twist``, or ``TwistStamped`` with ``cmd_vel_stamped``); publishes the
two mocap poses at ~120 Hz (sensor-data QoS on ROS 2), ``scan`` and ``/clock`` (run every other node on
simulated time: ``/use_sim_time`` on ROS 1, ``use_sim_time`` on ROS 2); for checks, the exact state on
``~truth`` and the command the base follows on ``~applied`` (latched, on change). ``~mocap_enabled``
(std_msgs/Bool) switches the mocap stream off and on (a lab's tracking loss, for tests). Before it starts the
clock it waits until the topics in ``wait_for`` have their subscribers, so no node misses the start.

Parameters: ``goal`` "X,Y" (the start layout's), ``seed``, ``obj``, ``scene``, ``limits``, ``pose_noise``
[position m, angle rad] or empty, ``mocap_rate``, ``command_timeout``, ``dropout_rate``, ``dropout_frames``,
``scan_rate``, ``rate`` (simulated seconds per wall second), ``max_time`` [s], ``wait_for``
["topic:subscribers", ...], ``wait_timeout``, ``start_delay``, ``cmd_vel_stamped``, ``frame_log`` (a JSON
file: the wall-clock time each mocap frame went out, by its stamp; for latency measurements).
"""

from __future__ import annotations

import json
import math
import threading
import time

import numpy as np

from mobipush.ros.codec import EstimatorHealth
from mobipush.ros.messages import command_of, goal_param, pose_msg, push_state_msg, scan_msg, twist_msg
from mobipush.ros.port import TOPICS, NodeLogic
from mobipush.ros.sim_lab import SimLabConfig, SimulatedLab
from mobipush.world import LidarConfig, PoseNoise, Scenario


def scenario_from_params(param) -> Scenario:
    from mobipush.spec.scenes import load_scene

    scene = param("scene", "", str)
    noise = param("pose_noise", [0.002, math.radians(0.5)])
    pose_noise = PoseNoise(float(noise[0]), float(noise[1])) if noise is not None and len(noise) else None
    limits = param("limits", "sim", str)
    obstacles = ()
    if scene:
        spec = load_scene(scene)
        obstacles, limits = spec.obstacles, spec.limits
    return Scenario(obj=param("obj", "box", str), obstacles=obstacles, limits=limits, pose_noise=pose_noise,
                    robot=param("robot", "husky", str))


class SimBridgeNode(NodeLogic):
    name = "sim_bridge"
    uses_sim_time = False  # it makes the clock

    def __init__(self, port):
        super().__init__(port)
        self.lock = threading.RLock()
        self.lab: SimulatedLab | None = None

    def configure(self) -> None:
        port, param = self.port, self.port.param
        self.goal = goal_param(param("goal", "3,0")) or (3.0, 0.0)
        self.seed = param("seed", 0, int)
        config = SimLabConfig(mocap_rate=param("mocap_rate", 120.0, float),
                              command_timeout=param("command_timeout", 0.5, float),
                              dropout_rate=param("dropout_rate", 0.0, float),
                              dropout_frames=param("dropout_frames", 12, int), scan_rate=param("scan_rate", 10.0, float))
        self.lab = SimulatedLab(scenario_from_params(param), self.goal, self.seed, config)
        self.rate, self.max_time = param("rate", 1.0, float), param("max_time", math.inf, float)
        self.wait_for = list(param("wait_for", []) or [])
        self.wait_timeout, self.start_delay = param("wait_timeout", 60.0, float), param("start_delay", 0.5, float)
        stamped = param("cmd_vel_stamped", False, bool)
        self.frame_log = param("frame_log", "", str)
        self.frames: list[tuple[float, float]] = []  # (stamp, wall-clock time published)
        self.clock_pub = port.publisher("/clock", "rosgraph_msgs/Clock", "reliable", 10)
        self.robot_pub = port.publisher(TOPICS["robot_pose"], "geometry_msgs/PoseStamped", "sensor", 10)
        self.object_pub = port.publisher(TOPICS["object_pose"], "geometry_msgs/PoseStamped", "sensor", 10)
        self.scan_pub = port.publisher(TOPICS["scan"], "sensor_msgs/LaserScan", "sensor", 2)
        self.truth_pub = port.publisher("~truth", "std_msgs/Float64MultiArray", "reliable", 10)
        self.applied_pub = port.publisher("~applied", "geometry_msgs/Twist", "latched", 10)
        port.subscribe(TOPICS["cmd_vel"], "geometry_msgs/TwistStamped" if stamped else "geometry_msgs/Twist",
                       self.on_cmd, "reliable", 1)
        port.subscribe("~mocap_enabled", "std_msgs/Bool", self.on_mocap_enabled, "reliable", 1)

    def on_cmd(self, msg) -> None:
        with self.lock:
            if self.lab is not None:
                self.lab.command(command_of(msg))

    def on_mocap_enabled(self, msg) -> None:
        with self.lock:
            if self.lab is not None:
                self.lab.mocap_enabled = bool(msg.data)

    def publish_clock(self, t: float) -> None:
        clock = self.port.msg("rosgraph_msgs/Clock")()
        clock.clock = self.port.stamp(t)
        self.clock_pub.publish(clock)

    def subscribers_ready(self) -> bool:
        """True when every ``"topic:n"`` of ``wait_for`` has at least ``n`` subscribers."""
        for item in self.wait_for:
            topic, _, count = item.rpartition(":")
            if self.port.subscriber_count(topic) < int(count):
                return False
        return True

    def run(self) -> None:
        """Wait for the subscribers, then run the lab at ``rate`` times real time until ``max_time`` or shutdown."""
        port, lab = self.port, self.lab
        deadline = time.monotonic() + self.wait_timeout
        while port.ok() and self.wait_for and not self.subscribers_ready():
            self.publish_clock(0.0)
            if time.monotonic() > deadline:
                port.log("error", f"sim_bridge: subscribers of {self.wait_for} did not appear; starting anyway")
                break
            time.sleep(0.05)
        time.sleep(self.start_delay)  # connections follow the registrations
        port.log("info", f"sim_bridge: episode seed {self.seed}, goal {self.goal}, {1.0 / lab.slice_dt:.0f} Hz mocap, "
                         f"{self.rate:.2f}x real time")
        lidar, applied = LidarConfig(), None
        start = time.monotonic()
        while port.ok() and lab.time < self.max_time:
            with self.lock:
                frame = lab.advance()
            stamp = frame.time
            self.publish_clock(stamp)
            if frame.robot_pose is not None:
                self.robot_pub.publish(pose_msg(port, stamp, frame.robot_pose))
                self.object_pub.publish(pose_msg(port, stamp, frame.object_pose))
                if self.frame_log:
                    self.frames.append((stamp, time.time()))
            if self.truth_pub.subscribers():
                self.truth_pub.publish(push_state_msg(port, frame.truth, EstimatorHealth()))
            if applied is None or np.any(frame.command != applied):
                applied = frame.command
                self.applied_pub.publish(twist_msg(port, frame.command))
            if lab.scan_due() and self.scan_pub.subscribers():
                self.scan_pub.publish(scan_msg(port, stamp, *lab.scan(lidar), lidar.max_range))
            delay = start + stamp / self.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)


    def shutdown(self) -> None:
        if self.frame_log and self.frames:
            stamps, walls = zip(*self.frames)
            with open(self.frame_log, "w") as f:
                json.dump({"stamps_s": stamps, "wall_s": walls}, f)
            self.frames = []
        super().shutdown()
