"""A test node for the end-to-end tests (tests/test_ros_e2e.py). Results as JSON files in OUT_DIR.

    python tests/ros_probe.py OUT_DIR            stop the mocap mid-push and time the watchdog, then wait for the
                                                 test to kill the controller and time the base's command timeout
    python tests/ros_probe.py OUT_DIR corridor   give a corridor_planner a goal and an object state, and report
                                                 the costmap, corridor and path it publishes
(with ROS_MASTER_URI of the stack under test)
"""

import json
import sys
import time
from pathlib import Path

import rosgraph
import rospy
from geometry_msgs.msg import PoseStamped, Twist
from std_msgs.msg import Bool

OUT = Path(sys.argv[1])
PUSH_BEFORE_STOP = 2.5  # simulated s of pushing before the mocap stops
MOCAP_OFF = 1.0  # s without mocap


def wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline or rospy.is_shutdown():
            (OUT / "error.json").write_text(json.dumps({"error": f"timed out waiting for {what}"}))
            sys.exit(1)
        time.sleep(0.005)


def main() -> None:
    master = rosgraph.Master("/probe")
    deadline = time.monotonic() + 60
    while not (master.hasParam("/use_sim_time") and master.getParam("/use_sim_time")):  # follow the lab's clock
        if time.monotonic() > deadline:
            sys.exit(2)
        time.sleep(0.05)
    rospy.init_node("probe")
    seen = {"pose": None, "cmds": [], "applied": []}

    def on_pose(msg: PoseStamped) -> None:
        seen["pose"] = msg.header.stamp.to_sec()

    rospy.Subscriber("/mocap_node/robot/pose", PoseStamped, on_pose, queue_size=50)
    rospy.Subscriber("cmd_vel", Twist, lambda m: seen["cmds"].append((rospy.get_time(), m.linear.x, m.angular.z)))
    rospy.Subscriber("sim_bridge/applied", Twist, lambda m: seen["applied"].append((rospy.get_time(), m.linear.x)))
    mocap = rospy.Publisher("sim_bridge/mocap_enabled", Bool, queue_size=1, latch=True)

    def pushing() -> bool:
        return bool(seen["cmds"]) and seen["cmds"][-1][1] > 0.05 and rospy.get_time() > PUSH_BEFORE_STOP

    wait_for(pushing, 120.0, "the push to start")
    mocap.publish(Bool(data=False))
    off_at = rospy.get_time()
    wait_for(lambda: rospy.get_time() > off_at + MOCAP_OFF, 30.0, "the mocap gap")
    last_pose = seen["pose"]
    zeros = [t for t, v, w in seen["cmds"] if t > last_pose and v == 0.0 and w == 0.0]
    nonzero_after = [t for t, v, w in seen["cmds"] if zeros and t > zeros[0] and (v or w)]
    mocap.publish(Bool(data=True))
    on_at = rospy.get_time()
    wait_for(lambda: any(t > on_at and v > 0.05 for t, v, _ in seen["cmds"]), 30.0, "the push to resume")
    (OUT / "watchdog.json").write_text(json.dumps({
        "last_pose": last_pose, "first_zero": zeros[0] if zeros else None,
        "zero_delay": zeros[0] - last_pose if zeros else None, "nonzero_while_stale": len(nonzero_after)}))
    wait_for(lambda: (OUT / "killed").exists(), 60.0, "the controller to be killed")
    killed_at = rospy.get_time()

    def stopped_after_the_last_command() -> bool:
        """The base's latest applied command is zero and came after the last command received (on a loaded
        machine the zero applied in the mocap gap can still be the latest when the controller is killed)."""
        if not (seen["applied"] and seen["cmds"]):
            return False
        at, speed = seen["applied"][-1]
        return speed == 0.0 and at > killed_at - 1 and at > seen["cmds"][-1][0]

    wait_for(stopped_after_the_last_command, 30.0, "the base to stop")
    last_cmd = max(t for t, _, _ in seen["cmds"])
    (OUT / "timeout.json").write_text(json.dumps({
        "last_cmd": last_cmd, "applied_zero": seen["applied"][-1][0], "stop_delay": seen["applied"][-1][0] - last_cmd}))


def corridor() -> None:
    from nav_msgs.msg import OccupancyGrid, Path
    from std_msgs.msg import Float64MultiArray, String

    from mobipush.core import PushState
    from mobipush.ros.codec import EstimatorHealth
    from mobipush.ros.messages import push_state_msg
    from mobipush.ros.ros1 import Ros1Port

    rospy.init_node("probe")
    got = {}
    rospy.Subscriber("costmap", OccupancyGrid, lambda m: got.setdefault("costmap", m))
    rospy.Subscriber("corridor", OccupancyGrid, lambda m: got.setdefault("corridor", m))
    rospy.Subscriber("push_path", Path, lambda m: got.setdefault("path", m))
    status_pub = rospy.Publisher("push_status", String, queue_size=1, latch=True)  # as a controller that took a goal
    state_pub = rospy.Publisher("push_state", Float64MultiArray, queue_size=1, latch=True)
    status_pub.publish(String(data=json.dumps({"state": "pushing", "goal": [7.5, 3.5], "distance": 8.3,
                                               "stop_reason": None, "controller": "probe"})))
    state = PushState.from_poses([-0.66, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], time=0.0)
    deadline = time.monotonic() + 60
    while len(got) < 3 and time.monotonic() < deadline:
        state_pub.publish(push_state_msg(Ros1Port(), state, EstimatorHealth()))
        time.sleep(0.2)
    path = got.get("path")
    (OUT / "corridor.json").write_text(json.dumps({
        "topics": sorted(got), "costmap_cells": len(got["costmap"].data) if "costmap" in got else 0,
        "corridor_values": sorted(set(got["corridor"].data)) if "corridor" in got else [],
        "path_start": [path.poses[0].pose.position.x, path.poses[0].pose.position.y] if path else None,
        "path_end": [path.poses[-1].pose.position.x, path.poses[-1].pose.position.y] if path else None}))


if __name__ == "__main__":
    corridor() if sys.argv[2:] == ["corridor"] else main()
