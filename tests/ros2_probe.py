"""A plain ROS 2 client for the end-to-end tests (tests/test_ros2_e2e.py): rclpy and standard messages only, no
mobipush, as a lab's own tools would be. Results as JSON files in OUT_DIR.

    python tests/ros2_probe.py OUT_DIR goal X Y       send goal_pose, watch push_status until `arrived`
    python tests/ros2_probe.py OUT_DIR watchdog       stop the mocap mid-push and time the zero command, then wait
                                                      for the test to kill the controller and time the base's stop
    python tests/ros2_probe.py OUT_DIR lifecycle      drive push_controller through its lifecycle transitions
                                                      (the lab on stamped commands)
    python tests/ros2_probe.py OUT_DIR corridor STATE give a corridor_planner a goal (push_status) and a state
                                                      (STATE: JSON {"label", "data"} of a push_state), then join
                                                      late and read the latched costmap, corridor and path
(with the ROS_DOMAIN_ID of the graph under test)
"""

import json
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Path as PathMsg
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool, String
from visualization_msgs.msg import MarkerArray

OUT = Path(sys.argv[1])
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
SENSOR = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
PUSH_BEFORE_STOP = 2.5  # simulated s of pushing before the mocap stops
MOCAP_OFF = 1.0  # s without mocap


def fail(what: str) -> None:
    (OUT / "error.json").write_text(json.dumps({"error": what}))
    sys.exit(1)


def spin_until(node, condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            fail(f"timed out waiting for {what}")
        rclpy.spin_once(node, timeout_sec=0.01)


def seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def goal(x: float, y: float) -> None:
    node = rclpy.create_node("goal_client")
    statuses, seen = [], {"diagnostics": [], "markers": 0, "plans": 0}
    node.create_subscription(String, "push_status", lambda m: statuses.append(json.loads(m.data)), LATCHED)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: seen["diagnostics"].extend(s.name for s in m.status), 10)
    node.create_subscription(MarkerArray, "push_markers",
                             lambda m: seen.__setitem__("markers", max(seen["markers"], len(m.markers))), 10)
    node.create_subscription(PathMsg, "planned_path", lambda m: seen.__setitem__("plans", seen["plans"] + 1), 10)
    pub = node.create_publisher(PoseStamped, "goal_pose", 10)
    spin_until(node, lambda: pub.get_subscription_count() > 0 and statuses, 60.0, "the controller")
    msg = PoseStamped()
    msg.header.frame_id = "map"  # refused: not the world frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.orientation.w = x, y, 1.0
    pub.publish(msg)
    pause = time.monotonic()
    spin_until(node, lambda: time.monotonic() > pause + 1.0, 5.0, "")
    refused = all(s["goal"] is None for s in statuses)
    msg.header.frame_id = "world"
    pub.publish(msg)
    spin_until(node, lambda: statuses[-1]["state"] in ("arrived", "stalled", "failed") and statuses[-1]["goal"],
               300.0, "the push to end")
    (OUT / "goal.json").write_text(json.dumps({"refused_map_frame": refused, "final": statuses[-1],
                                               "diagnostics": sorted(set(seen["diagnostics"])),
                                               "most_markers": seen["markers"], "plans": seen["plans"],
                                               "states": sorted({s["state"] for s in statuses}),
                                               "keys": sorted(statuses[-1])}))


def watchdog() -> None:
    node = rclpy.create_node("probe", parameter_overrides=[Parameter("use_sim_time", value=True)])
    seen = {"pose": None, "cmds": [], "applied": []}

    def now() -> float:
        return node.get_clock().now().nanoseconds * 1e-9

    def on_pose(msg: PoseStamped) -> None:
        seen["pose"] = seconds(msg.header.stamp)

    node.create_subscription(PoseStamped, "/mocap_node/robot/pose", on_pose, SENSOR)
    node.create_subscription(Twist, "cmd_vel", lambda m: seen["cmds"].append((now(), m.linear.x, m.angular.z)), 50)
    node.create_subscription(Twist, "sim_bridge/applied", lambda m: seen["applied"].append((now(), m.linear.x)),
                             LATCHED)
    mocap = node.create_publisher(Bool, "sim_bridge/mocap_enabled", 1)

    def pushing() -> bool:
        return bool(seen["cmds"]) and seen["cmds"][-1][1] > 0.05 and now() > PUSH_BEFORE_STOP

    spin_until(node, pushing, 120.0, "the push to start")
    mocap.publish(Bool(data=False))
    off_at = now()
    spin_until(node, lambda: now() > off_at + MOCAP_OFF, 30.0, "the mocap gap")
    last_pose = seen["pose"]
    zeros = [t for t, v, w in seen["cmds"] if t > last_pose and v == 0.0 and w == 0.0]
    nonzero_after = [t for t, v, w in seen["cmds"] if zeros and t > zeros[0] and (v or w)]
    mocap.publish(Bool(data=True))
    on_at = now()
    spin_until(node, lambda: any(t > on_at and v > 0.05 for t, v, _ in seen["cmds"]), 30.0, "the push to resume")
    (OUT / "watchdog.json").write_text(json.dumps({
        "last_pose": last_pose, "first_zero": zeros[0] if zeros else None,
        "zero_delay": zeros[0] - last_pose if zeros else None, "nonzero_while_stale": len(nonzero_after)}))
    spin_until(node, lambda: (OUT / "killed").exists(), 60.0, "the controller to be killed")
    killed_at = now()

    def stopped_after_the_last_command() -> bool:
        if not (seen["applied"] and seen["cmds"]):
            return False
        at, speed = seen["applied"][-1]
        return speed == 0.0 and at > killed_at - 1 and at > seen["cmds"][-1][0]

    spin_until(node, stopped_after_the_last_command, 30.0, "the base to stop")
    last_cmd = max(t for t, _, _ in seen["cmds"])
    (OUT / "timeout.json").write_text(json.dumps({
        "last_cmd": last_cmd, "applied_zero": seen["applied"][-1][0], "stop_delay": seen["applied"][-1][0] - last_cmd}))


def lifecycle() -> None:
    from geometry_msgs.msg import TwistStamped

    node = rclpy.create_node("lifecycle_client")
    cmds = []
    node.create_subscription(TwistStamped, "cmd_vel",
                             lambda m: cmds.append((time.monotonic(), m.twist.linear.x, m.twist.angular.z)), 50)
    change = node.create_client(ChangeState, "push_controller/change_state")
    get = node.create_client(GetState, "push_controller/get_state")
    spin_until(node, lambda: change.service_is_ready() and get.service_is_ready(), 60.0, "the lifecycle services")

    def call(client, request):
        future = client.call_async(request)
        spin_until(node, future.done, 120.0, f"{type(request).__name__}")
        return future.result()

    def state() -> str:
        return call(get, GetState.Request()).current_state.label

    def transition(ident: int) -> bool:
        return bool(call(change, ChangeState.Request(transition=Transition(id=ident))).success)

    report = {"start": state()}
    report["configure"] = transition(Transition.TRANSITION_CONFIGURE)
    report["after_configure"] = state()
    report["activate"] = transition(Transition.TRANSITION_ACTIVATE)
    report["after_activate"] = state()
    spin_until(node, lambda: len(cmds) >= 5, 60.0, "commands while active")
    report["commands_while_active"] = len(cmds)
    sent = time.monotonic()
    report["deactivate"] = transition(Transition.TRANSITION_DEACTIVATE)
    done = time.monotonic()
    report["after_deactivate"] = state()
    spin_until(node, lambda: time.monotonic() > done + 2.0, 10.0, "")
    report["commands_after_deactivate"] = [[t - done, v, w] for t, v, w in cmds if t > sent]
    report["cleanup"] = transition(Transition.TRANSITION_CLEANUP)
    report["after_cleanup"] = state()
    report["configure_again"] = transition(Transition.TRANSITION_CONFIGURE)
    report["shutdown"] = transition(Transition.TRANSITION_INACTIVE_SHUTDOWN)
    (OUT / "lifecycle.json").write_text(json.dumps(report))


def corridor(encoded: str) -> None:
    from nav_msgs.msg import OccupancyGrid
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    state = json.loads(encoded)
    node = rclpy.create_node("corridor_client")
    status = node.create_publisher(String, "push_status", LATCHED)
    states = node.create_publisher(Float64MultiArray, "push_state", 10)
    spin_until(node, lambda: status.get_subscription_count() > 0 and states.get_subscription_count() > 0, 60.0,
               "the corridor planner")
    status.publish(String(data=json.dumps({"state": "pushing", "goal": [7.5, 3.5], "distance": 8.3,
                                           "stop_reason": None, "controller": "probe"})))
    msg = Float64MultiArray(data=[float(v) for v in state["data"]])
    msg.layout.dim = [MultiArrayDimension(label=state["label"], size=len(state["data"]), stride=1)]
    start = time.monotonic()
    spin_until(node, lambda: time.monotonic() > start + 3.0 or states.publish(msg) or False, 10.0, "")
    late = rclpy.create_node("late_joiner")  # joins after everything was published: latching must deliver
    got = {}
    late.create_subscription(OccupancyGrid, "costmap", lambda m: got.setdefault("costmap", m), LATCHED)
    late.create_subscription(OccupancyGrid, "corridor", lambda m: got.setdefault("corridor", m), LATCHED)
    late.create_subscription(PathMsg, "push_path", lambda m: got.setdefault("path", m), LATCHED)
    spin_until(late, lambda: len(got) == 3, 60.0, "the latched costmap, corridor and path")
    path = got["path"]
    (OUT / "corridor.json").write_text(json.dumps({
        "topics": sorted(got), "costmap_cells": len(got["costmap"].data),
        "corridor_values": sorted(set(got["corridor"].data)),
        "path_start": [path.poses[0].pose.position.x, path.poses[0].pose.position.y],
        "path_end": [path.poses[-1].pose.position.x, path.poses[-1].pose.position.y]}))


if __name__ == "__main__":
    rclpy.init()
    mode = sys.argv[2]
    {"goal": lambda: goal(float(sys.argv[3]), float(sys.argv[4])), "watchdog": watchdog, "lifecycle": lifecycle,
     "corridor": lambda: corridor(sys.argv[3])}[mode]()
    rclpy.try_shutdown()
