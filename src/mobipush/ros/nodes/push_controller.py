"""``push_controller``: a registered controller behind the watchdog (:class:`~mobipush.ros.push_loop.PushControlLoop`).

Subscribes ``push_state`` and ``push_goal`` (geometry_msgs/PointStamped); acts on every new state and publishes
``cmd_vel``; a 50 Hz watchdog sends zero as soon as the state is older than ``~stale_timeout`` (0.25 s), NaN,
missing or flagged stale, and once the episode protocol has ended the push. Publishes ``planned_path``
(nav_msgs/Path of the object along the plan), ``push_status`` (JSON, latched: waiting / running / stopped /
finished and why) and ``~diagnostics`` (JSON: cost, latency, warnings) with every command.

Parameters: ``~controller`` (mppi), ``~goal`` "X,Y" (published on ``push_goal``; optional), ``~seed``, ``~obj``,
``~limits``, ``~samples``, ``~model``, ``~scene``, ``~device``, ``~stale_timeout``, ``~command_delay`` (the base's
measured actuation delay the MPPI plans ahead over, s; 0), ``~estimate_delay`` (infer it while pushing;
false), ``~timeout`` (the protocol's, s),
``~stop_when_done`` (use the controller's own stop rule too), ``~latency_log`` (a file for the latencies),
``~costmap_topic`` (plan the corridor MPPI's corridors on a corridor_planner's costmap instead of ``~scene``'s),
``~live_port`` (stream the push to Foxglove on this port; 0: off) and ``~live_mcap`` (record that scene to a file).
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import rospy
from geometry_msgs.msg import PointStamped, Twist
from nav_msgs.msg import OccupancyGrid, Path
from std_msgs.msg import Float64MultiArray, String

from mobipush.core.episode import EpisodeProtocol
from mobipush.core.state import PushState
from mobipush.errors import InputError
from mobipush.registry import ControllerRequest, default_registry
from mobipush.robot import limit_profile
from mobipush.ros.corridor_service import costmap_from_occupancy
from mobipush.ros.nodes.common import (
    TOPICS,
    goal_param,
    grid_of,
    json_msg,
    param,
    path_msg,
    push_state_of,
    twist_msg,
)
from mobipush.ros.push_loop import LoopOutput, PushControlLoop


def build_loop() -> tuple[PushControlLoop, str]:
    import torch

    threads = str(param("threads", "1", str))  # N, or auto: chosen per push from the measured step times (mppi)
    name = param("controller", "mppi", str)
    if threads != "auto":
        if not threads.isdigit() or int(threads) < 1:
            raise InputError(f"parameter ~threads={threads!r}: an integer >= 1 or auto")
        torch.set_num_threads(int(threads))
    samples = param("samples", 0, int) or None
    scene = param("scene", "", str) or None
    limits = param("limits", "sim", str)
    command_delay = param("command_delay", 0.0, float)  # the base's measured actuation delay [s] (mppi only)
    estimate_delay = param("estimate_delay", False, bool)  # ... or inferred while pushing
    options = {}
    if name == "mppi" and command_delay:
        options["command_delay"] = command_delay
    if name == "mppi" and estimate_delay:
        options["estimate_delay"] = True
    if name == "mppi" and threads == "auto":
        options["threads"] = "auto"
    elif threads == "auto":
        torch.set_num_threads(1)
    request = ControllerRequest(limits=limits, obj=param("obj", "box", str), seed=param("seed", 0, int),
                                device=param("device", "cpu", str), model=param("model", "default", str),
                                samples=samples, scene=scene, options=options)
    controller = default_registry().build(name, request)
    timeout = param("timeout", 90.0 if scene else 30.0, float)
    protocol = EpisodeProtocol(timeout=timeout, stop_when_done=param("stop_when_done", False, bool))
    warm_up(controller)
    return PushControlLoop(controller, limit_profile(limits), protocol, param("stale_timeout", 0.25, float),
                           seed=param("seed", 0, int)), name


def warm_up(controller) -> None:
    """One plan on a made-up state, so the first real state does not pay for loading and first-call costs."""
    robot, obj = np.array([-0.66, 0.0, 0.0, 0.0, 0.0]), np.zeros(6)
    controller.act(PushState.from_poses(robot, obj, time=0.0), (1.0, 0.0))
    controller.reset(0)


def use_costmap(controller, costmap, device: str) -> None:
    """Plan the corridor MPPI's corridors on ``costmap`` (a corridor_planner's): the first one gives the controller
    its planner, later ones replan it when their costs changed."""
    from mobipush.control.corridor_cost import CorridorWeights
    from mobipush.control.corridor_planner import CorridorPlanner

    if not hasattr(controller, "planner"):
        rospy.logerr_once("push_controller: this controller does not plan corridors; ~costmap_topic is ignored")
        return
    if controller.planner is None:
        controller.planner = CorridorPlanner(costmap, controller.pushing.weights, CorridorWeights(), device=device)
    else:
        controller.planner.update_costmap(costmap)


def main() -> None:
    rospy.init_node("push_controller")
    loop, name = build_loop()
    lock = threading.RLock()
    cmd_pub = rospy.Publisher(TOPICS["cmd_vel"], Twist, queue_size=1, tcp_nodelay=True)
    path_pub = rospy.Publisher(TOPICS["planned_path"], Path, queue_size=1)
    status_pub = rospy.Publisher(TOPICS["push_status"], String, queue_size=10, latch=True)
    goal_pub = rospy.Publisher(TOPICS["push_goal"], PointStamped, queue_size=1, latch=True)
    diag_pub = rospy.Publisher("~diagnostics", String, queue_size=10)
    latencies: list[float] = []
    state_times: list[float] = []
    ages: list[float] = []  # ROS time from the measurements a state rests on to its command
    act_times: list[float] = []  # of the latency, the controller's own computation
    last = {"status": None, "reason": None}
    log_path = param("latency_log", "", str)
    view = None
    live_port, live_mcap = param("live_port", 0, int), param("live_mcap", "", str)
    if live_port or live_mcap:
        from mobipush.live import LiveView
        from mobipush.objects import parse_object_spec

        view = LiveView(parse_object_spec(param("obj", "box", str)), port=live_port or None, mcap=live_mcap or None)
        rospy.loginfo("push_controller: live view %s", f"on ws://127.0.0.1:{view.port}" if live_port else live_mcap)

    def report(out: LoopOutput, now: float, latency: float | None = None) -> None:
        if (out.status, out.reason) != (last["status"], last["reason"]):
            last["status"], last["reason"] = out.status, out.reason
            status_pub.publish(json_msg({"status": out.status, "reason": out.reason, "time": now, "controller": name,
                                         "goal": None if loop.goal is None else loop.goal.tolist()}))
        if out.command is not None:
            info = {k: v for k, v in out.info.items() if isinstance(v, int | float)}
            diag_pub.publish(json_msg({"time": now, "status": out.status, "reason": out.reason,
                                       "command": out.command.tolist(), "latency": latency, "info": info,
                                       "warnings": loop.warnings}))

    def on_state(msg: Float64MultiArray) -> None:
        received = time.perf_counter()
        with lock:
            now = rospy.get_time()
            try:
                state, health = push_state_of(msg)
            except ValueError as err:
                rospy.logerr_throttle(5.0, f"push_controller: {err}")
                return
            acting = time.perf_counter()
            out = loop.on_state(state, now, health.stale)
            acted = time.perf_counter()
            if out.command is not None:
                cmd_pub.publish(twist_msg(out.command))
            latency = time.perf_counter() - received
            if out.status == "running":
                latencies.append(latency)
                act_times.append(acted - acting)
                state_times.append(state.time)
                ages.append(rospy.get_time() - state.time)
            planner = getattr(loop.controller, "planned_path", None)
            plan = planner() if planner is not None and out.status == "running" else None
            report(out, now, latency)
        if plan is not None:
            path_pub.publish(path_msg(plan[:, 2:4], now))
        if view is not None and loop.goal is not None:
            corridor = getattr(getattr(loop.controller, "planner", None), "corridor", None)
            view.show(state, loop.goal, plan=plan[:, 2:4] if plan is not None else None,
                      guide=corridor.guide if corridor is not None else None)

    def on_goal(msg: PointStamped) -> None:
        with lock:
            loop.set_goal((msg.point.x, msg.point.y))

    def watchdog(_event) -> None:
        with lock:
            now = rospy.get_time()
            out = loop.watchdog(now)
            if out.command is not None:
                cmd_pub.publish(twist_msg(out.command))
                report(out, now)

    def on_shutdown() -> None:
        cmd_pub.publish(twist_msg(np.zeros(2)))
        if view is not None:
            view.close()
        if log_path and latencies:
            with open(log_path, "w") as f:
                json.dump({"controller": name, "latencies_s": latencies, "state_times_s": state_times,
                           "state_ages_s": ages, "act_s": act_times}, f)

    rospy.on_shutdown(on_shutdown)
    rospy.Subscriber(TOPICS["push_goal"], PointStamped, on_goal, queue_size=1)
    rospy.Subscriber(TOPICS["push_state"], Float64MultiArray, on_state, queue_size=1, tcp_nodelay=True)
    goal = goal_param(param("goal", ""))
    if goal is not None:
        with lock:
            loop.set_goal(goal)
        point = PointStamped()
        point.header.stamp = rospy.Time.from_sec(rospy.get_time())
        point.header.frame_id = "world"
        point.point.x, point.point.y = goal
        goal_pub.publish(point)
    costmap_topic = param("costmap_topic", "", str)
    if costmap_topic:
        def on_costmap(msg: OccupancyGrid) -> None:
            values, grid = grid_of(msg)
            with lock:
                use_costmap(loop.controller, costmap_from_occupancy(values, grid), param("device", "cpu", str))

        rospy.Subscriber(costmap_topic, OccupancyGrid, on_costmap, queue_size=1)
    rospy.Timer(rospy.Duration(0.02), watchdog)
    rospy.spin()


if __name__ == "__main__":
    main()
