"""``sim_bridge``: the simulated lab (:class:`~mobipush.ros.sim_lab.SimulatedLab`) on the lab's topics.

Subscribes ``cmd_vel``; publishes the two mocap poses at ~120 Hz, ``scan`` and ``/clock`` (run every other
node with ``/use_sim_time`` true); for checks, the exact state on ``~truth`` and the command the base follows
on ``~applied`` (latched, on change). ``~mocap_enabled`` (std_msgs/Bool) switches the mocap stream off and on
(a lab's tracking loss, for tests). Before it starts the clock it waits until the topics in ``~wait_for``
have their subscribers, so no node misses the start.

Parameters: ``~goal`` "X,Y", ``~seed``, ``~obj``, ``~scene``, ``~limits``, ``~pose_noise`` [position m,
angle rad] or empty, ``~mocap_rate``, ``~command_timeout``, ``~dropout_rate``, ``~dropout_frames``,
``~rate`` (simulated seconds per wall second), ``~max_time`` [s], ``~wait_for`` ["topic:subscribers", ...].
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import rosgraph
import rospy
from geometry_msgs.msg import PoseStamped, Twist
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Bool, Float64MultiArray

from mobipush.ros.codec import EstimatorHealth
from mobipush.ros.nodes.common import TOPICS, command_of, goal_param, param, pose_msg, push_state_msg, twist_msg
from mobipush.ros.sim_lab import SimLabConfig, SimulatedLab
from mobipush.world import LidarConfig, PoseNoise, Scenario


def scenario_from_params() -> Scenario:
    from mobipush.scenes import load_scene

    scene = param("scene", "", str)
    noise = param("pose_noise", [0.002, math.radians(0.5)])
    pose_noise = PoseNoise(float(noise[0]), float(noise[1])) if noise else None
    limits = param("limits", "sim", str)
    obstacles = ()
    if scene:
        spec = load_scene(scene)
        obstacles, limits = spec.obstacles, spec.limits
    return Scenario(obj=param("obj", "box", str), obstacles=obstacles, limits=limits, pose_noise=pose_noise)


def subscribers_ready(requirements: list[str]) -> bool:
    """True when every ``"topic:n"`` has at least ``n`` subscribers registered with the master."""
    _pubs, subs, _srvs = rosgraph.Master(rospy.get_name()).getSystemState()
    counts = {topic: len(nodes) for topic, nodes in subs}
    for item in requirements:
        topic, _, count = item.rpartition(":")
        if counts.get(rospy.resolve_name(topic), 0) < int(count):
            return False
    return True


def main() -> None:
    rospy.init_node("sim_bridge", disable_signals=False)
    goal = goal_param(param("goal", "3,0")) or (3.0, 0.0)
    config = SimLabConfig(mocap_rate=param("mocap_rate", 120.0, float), command_timeout=param("command_timeout", 0.5, float),
                          dropout_rate=param("dropout_rate", 0.0, float), dropout_frames=param("dropout_frames", 12, int),
                          scan_rate=param("scan_rate", 10.0, float))
    lab = SimulatedLab(scenario_from_params(), goal, param("seed", 0, int), config)
    rate, max_time = param("rate", 1.0, float), param("max_time", math.inf, float)
    lidar = LidarConfig()
    lock = threading.RLock()

    def on_cmd(msg: Twist) -> None:
        with lock:
            lab.command(command_of(msg))

    def on_mocap_enabled(msg: Bool) -> None:
        with lock:
            lab.mocap_enabled = bool(msg.data)

    clock = rospy.Publisher("/clock", Clock, queue_size=10)
    robot_pub = rospy.Publisher(TOPICS["robot_pose"], PoseStamped, queue_size=10)
    object_pub = rospy.Publisher(TOPICS["object_pose"], PoseStamped, queue_size=10)
    scan_pub = rospy.Publisher(TOPICS["scan"], LaserScan, queue_size=2)
    truth_pub = rospy.Publisher("~truth", Float64MultiArray, queue_size=10)
    applied_pub = rospy.Publisher("~applied", Twist, queue_size=10, latch=True)  # what the base follows, on change
    applied = [None]
    rospy.Subscriber(TOPICS["cmd_vel"], Twist, on_cmd, queue_size=1, tcp_nodelay=True)
    rospy.Subscriber("~mocap_enabled", Bool, on_mocap_enabled, queue_size=1)

    def publish_clock(t: float) -> None:
        clock.publish(Clock(clock=rospy.Time.from_sec(t)))

    wait_for = list(param("wait_for", []) or [])
    deadline = time.monotonic() + param("wait_timeout", 60.0, float)
    while not rospy.is_shutdown() and wait_for and not subscribers_ready(wait_for):
        publish_clock(0.0)
        if time.monotonic() > deadline:
            rospy.logerr("sim_bridge: subscribers of %s did not appear; starting anyway", wait_for)
            break
        time.sleep(0.05)
    time.sleep(param("start_delay", 0.5, float))  # connections follow the master's registrations
    rospy.loginfo("sim_bridge: episode seed %d, goal %s, %.0f Hz mocap, %.2fx real time",
                  param("seed", 0, int), goal, 1.0 / lab.slice_dt, rate)
    start = time.monotonic()
    while not rospy.is_shutdown() and lab.time < max_time:
        with lock:
            frame = lab.advance()
        stamp = frame.time
        publish_clock(stamp)
        if frame.robot_pose is not None:
            robot_pub.publish(pose_msg(stamp, frame.robot_pose))
            object_pub.publish(pose_msg(stamp, frame.object_pose))
        if truth_pub.get_num_connections():
            truth_pub.publish(push_state_msg(frame.truth, EstimatorHealth()))
        if applied[0] is None or np.any(frame.command != applied[0]):
            applied[0] = frame.command
            applied_pub.publish(twist_msg(frame.command))
        if lab.scan_due() and scan_pub.get_num_connections():
            scan_pub.publish(scan_msg(stamp, *lab.scan(lidar), lidar))
        delay = start + stamp / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)


def scan_msg(stamp: float, angles, ranges, lidar: LidarConfig) -> LaserScan:
    msg = LaserScan()
    msg.header.stamp = rospy.Time.from_sec(stamp)
    msg.header.frame_id = "base_link"
    msg.angle_min, msg.angle_max = float(angles[0]), float(angles[-1])
    msg.angle_increment = float(angles[1] - angles[0]) if len(angles) > 1 else 0.0
    msg.range_min, msg.range_max = 0.05, float(lidar.max_range)
    msg.ranges = [float(r) for r in ranges]
    return msg


if __name__ == "__main__":
    main()
