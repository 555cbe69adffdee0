"""``push_controller``: a registered controller behind the watchdog (:class:`~mobipush.ros.push_loop.PushControlLoop`).

Subscribes ``push_state``, ``goal_pose`` (geometry_msgs/PoseStamped, frame ``world`` or empty; its heading is a
pose goal's with ``goal_heading``, else ignored) and ``push_goal`` (geometry_msgs/PointStamped); a goal in another
frame is refused with a log line. Acts on every new state and publishes ``cmd_vel`` (``geometry_msgs/Twist``, or
``TwistStamped`` with ``cmd_vel_stamped``); a 50 Hz watchdog sends zero as soon as the state is older than ``stale_timeout``
(0.25 s), NaN, missing or flagged stale, and once the episode protocol has ended the push. Publishes
``push_status`` (JSON, :func:`~mobipush.ros.push_loop.push_status`; on every change and at 1 Hz), the accepted
goal on ``push_goal`` (latched), ``planned_path`` (nav_msgs/Path of the object along the plan),
``/diagnostics`` (diagnostic_msgs/DiagnosticArray at 1 Hz: state age, step time, warnings),
``push_markers`` (visualization_msgs/MarkerArray: robot, bumper, object, goal, sampled rollouts; only while
someone subscribes) and ``~diagnostics`` (JSON per command: cost, latency, warnings).

A managed node on ROS 2: ``configure`` loads the controller (and plans once, so the first state pays no
first-call costs), ``activate`` starts acting, ``deactivate`` and shutdown publish one zero command and then
nothing.

Parameters: ``controller`` (mppi), ``goal`` "X,Y" (optional), ``seed``, ``obj``, ``limits``, ``samples``, ``model``,
``scene``, ``device``, ``threads`` (N or auto), ``stale_timeout``, ``command_delay`` (the base's measured actuation
delay the MPPI plans ahead over, s; 0), ``estimate_delay`` (infer it while pushing; false), ``timeout`` (the
protocol's, s), ``collision_stop`` (with a ``scene``: end the push when the estimated poses put the robot or the
object against one of the scene's obstacles, by the simulation's contact rule,
:class:`~mobipush.planning.collisions.PoseCollisions`; true), ``arrival_radius`` (the shared stop's, m; 0.09),
``goal_heading`` (take ``goal_pose``'s heading: the object must arrive turned to it, within 10 degrees; false),
``stop_when_done`` (the controller's own stop rule too), ``latency_log`` (a file for the latencies), ``costmap_topic``
(plan the corridor MPPI's corridors on a corridor_planner's costmap instead of ``scene``'s), ``cmd_vel_stamped``,
``live_port`` (stream the push to Foxglove on this port; 0: off) and ``live_mcap`` (record that scene to a file).
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np

from mobipush.core.episode import (
    DEFAULT_ARRIVAL_RADIUS,
    EpisodeProtocol,
    arrival_stop,
    checked_arrival_radius,
    takes_heading,
)
from mobipush.core.state import PushState
from mobipush.errors import InputError
from mobipush.ros.messages import (
    goal_of_point,
    goal_of_pose,
    goal_param,
    grid_of,
    json_msg,
    path_msg,
    point_msg,
    push_state_of,
    twist_msg,
)
from mobipush.ros.port import TOPICS, NodeLogic
from mobipush.ros.push_loop import LoopOutput, PushControlLoop, push_status

WATCHDOG_PERIOD = 0.02
"""s between watchdog checks (50 Hz)."""


def build_loop(param) -> tuple[PushControlLoop, str]:
    """The controller the parameters name, behind its watchdog (``param(name, default, kind)`` reads one)."""
    import torch

    from mobipush.registry import ControllerRequest, default_registry, robot_limits
    from mobipush.spec.robot import limit_profile

    threads = str(param("threads", "1", str))  # N, or auto: chosen per push from the measured step times (mppi)
    name = param("controller", "mppi", str)
    if threads != "auto":
        if not threads.isdigit() or int(threads) < 1:
            raise InputError(f"parameter threads={threads!r}: an integer >= 1 or auto")
        torch.set_num_threads(int(threads))
    samples = param("samples", 0, int) or None
    scene = param("scene", "", str) or None
    limits = param("limits", "sim", str)
    command_delay = param("command_delay", 0.0, float)
    options = {}
    if name == "mppi" and command_delay:
        options["command_delay"] = command_delay
    if name == "mppi" and param("estimate_delay", False, bool):
        options["estimate_delay"] = True
    if name == "mppi" and threads == "auto":
        options["threads"] = "auto"
    elif threads == "auto":
        torch.set_num_threads(1)
    arrival_radius = checked_arrival_radius(param("arrival_radius", DEFAULT_ARRIVAL_RADIUS, float),
                                            "parameter arrival_radius")
    request = ControllerRequest(limits=limits, obj=param("obj", "box", str), robot=param("robot", "husky", str),
                                seed=param("seed", 0, int), device=param("device", "cpu", str),
                                model=param("model", "default", str), samples=samples, scene=scene, options=options,
                                arrival_radius=None if arrival_radius == DEFAULT_ARRIVAL_RADIUS else arrival_radius)
    controller = default_registry().build(name, request)
    timeout = param("timeout", 90.0 if scene else 30.0, float)
    protocol = EpisodeProtocol(timeout=timeout, stop_when_done=param("stop_when_done", False, bool),
                               **arrival_stop(arrival_radius))
    warm_up(controller)
    collisions = None
    if scene and param("collision_stop", True, bool):  # the map's obstacles against the estimated poses
        from mobipush.planning.collisions import PoseCollisions

        collisions = PoseCollisions(scene, obj=request.obj, robot=request.robot)
    return PushControlLoop(controller, limit_profile(robot_limits(request)), protocol,
                           param("stale_timeout", 0.25, float),
                           seed=param("seed", 0, int), collisions=collisions), name


def warm_up(controller) -> None:
    """One plan on a made-up state, so the first real state does not pay for loading and first-call costs."""
    robot, obj = np.array([-0.66, 0.0, 0.0, 0.0, 0.0]), np.zeros(6)
    controller.act(PushState.from_poses(robot, obj, time=0.0), (1.0, 0.0))
    controller.reset(0)


def use_costmap(controller, costmap, device: str) -> str | None:
    """Plan the corridor MPPI's corridors on ``costmap`` (a corridor_planner's): the first one gives the controller
    its planner, later ones replan it when their costs changed. Returns a problem to log, or None."""
    from mobipush.control.corridor_cost import CorridorWeights
    from mobipush.control.corridor_planner import CorridorPlanner

    if not hasattr(controller, "planner"):
        return "this controller does not plan corridors; costmap_topic is ignored"
    if controller.planner is None:
        controller.planner = CorridorPlanner(costmap, controller.pushing.weights, CorridorWeights(), device=device)
    else:
        controller.planner.update_costmap(costmap)
    return None


class LatencyLog:
    """The controller's timings while pushing, written as JSON at shutdown (``mobipush ros-sim`` reads them)."""

    def __init__(self, path: str, controller: str):
        self.path, self.controller = path, controller
        self.latencies: list[float] = []  # state message in -> cmd_vel out [s]
        self.state_times: list[float] = []
        self.ages: list[float] = []  # ROS time from the measurements a state rests on to its command
        self.act_times: list[float] = []  # of the latency, the controller's own computation
        self.act_cpu: list[float] = []  # of that, CPU time of the acting thread (less than act_times: preempted)
        self.sent_wall: list[float] = []  # wall-clock time each command went out

    def add(self, latency: float, act: float, state_time: float, age: float, act_cpu: float = float("nan")) -> None:
        self.sent_wall.append(time.time())
        self.latencies.append(latency)
        self.act_times.append(act)
        self.act_cpu.append(act_cpu)
        self.state_times.append(state_time)
        self.ages.append(age)

    def write(self) -> None:
        import torch

        if self.path and self.latencies:
            with open(self.path, "w") as f:
                json.dump({"controller": self.controller, "latencies_s": self.latencies,
                           "state_times_s": self.state_times, "state_ages_s": self.ages, "act_s": self.act_times,
                           "act_cpu_s": self.act_cpu, "torch_threads": torch.get_num_threads(),
                           "sent_wall_s": self.sent_wall}, f)


class PushControllerNode(NodeLogic):
    name = "push_controller"
    managed = True

    def __init__(self, port):
        super().__init__(port)
        self.lock = threading.RLock()
        self.loop: PushControlLoop | None = None
        self.controller_name = ""
        self.view = None
        self._last_status: tuple | None = None
        self._last_act_ms: float | None = None
        self._zero_pending = False

    # ------------------------------------------------------------------ lifecycle
    def configure(self) -> None:
        port = self.port
        self.loop, self.controller_name = build_loop(port.param)
        self.stamped = port.param("cmd_vel_stamped", False, bool)
        self.goal_heading = port.param("goal_heading", False, bool)
        if self.goal_heading and not takes_heading(self.loop.controller):
            raise InputError(f"parameter goal_heading: {self.controller_name} does not take a goal heading")
        self.device = port.param("device", "cpu", str)
        self.latency = LatencyLog(port.param("latency_log", "", str), self.controller_name)
        self.cmd_pub = port.publisher(TOPICS["cmd_vel"], "geometry_msgs/TwistStamped" if self.stamped
                                      else "geometry_msgs/Twist", "reliable", 1)
        self.path_pub = port.publisher(TOPICS["planned_path"], "nav_msgs/Path", "reliable", 1)
        self.status_pub = port.publisher(TOPICS["push_status"], "std_msgs/String", "latched", 10)
        self.goal_pub = port.publisher(TOPICS["push_goal"], "geometry_msgs/PointStamped", "latched", 1)
        self.json_diag_pub = port.publisher("~diagnostics", "std_msgs/String", "reliable", 10)
        self.diag_pub = port.publisher(TOPICS["diagnostics"], "diagnostic_msgs/DiagnosticArray", "reliable", 10)
        self.marker_pub = port.publisher(TOPICS["markers"], "visualization_msgs/MarkerArray", "reliable", 1)
        port.subscribe(TOPICS["push_state"], "std_msgs/Float64MultiArray", self.on_state, "reliable", 1)
        port.subscribe(TOPICS["goal_pose"], "geometry_msgs/PoseStamped", self.on_goal_pose, "reliable", 1)
        port.subscribe(TOPICS["push_goal"], "geometry_msgs/PointStamped", self.on_push_goal, "reliable", 1)
        costmap_topic = port.param("costmap_topic", "", str)
        if costmap_topic:
            port.subscribe(costmap_topic, "nav_msgs/OccupancyGrid", self.on_costmap, "latched", 1)
        port.timer(WATCHDOG_PERIOD, self.on_watchdog)
        port.timer(1.0, self.on_heartbeat)
        live_port, live_mcap = port.param("live_port", 0, int), port.param("live_mcap", "", str)
        if live_port or live_mcap:
            from mobipush.spec.objects import parse_object_spec
            from mobipush.viz.live import LiveView

            self.view = LiveView(parse_object_spec(port.param("obj", "box", str)), port=live_port or None,
                                 mcap=live_mcap or None)
            where = f"on ws://127.0.0.1:{self.view.port}" if live_port else live_mcap
            port.log("info", f"push_controller: live view {where}")
        goal = goal_param(port.param("goal", ""))
        if goal is not None:
            self.set_goal(goal)
        self.publish_status(force=True)

    def activate(self) -> None:
        with self.lock:
            super().activate()

    def deactivate(self) -> None:
        """Stop acting: one zero command, then nothing until activated again."""
        with self.lock:
            if self.active:
                self.cmd_pub.publish(self.command_msg(np.zeros(2)))
            super().deactivate()

    def cleanup(self) -> None:
        with self.lock:
            self.loop = None
            self.close_view()

    def shutdown(self) -> None:
        with self.lock:
            super().shutdown()
            if self.loop is not None:
                self.latency.write()
            self.close_view()

    def close_view(self) -> None:
        if self.view is not None:
            self.view.close()
            self.view = None

    # ------------------------------------------------------------------ inputs
    def set_goal(self, goal) -> None:
        with self.lock:
            self.loop.set_goal(goal)
            self.goal_pub.publish(point_msg(self.port, self.port.now(), self.loop.goal))
            self.publish_status()

    def on_goal_pose(self, msg) -> None:
        try:
            x, y, yaw = goal_of_pose(msg)
            self.set_goal((x, y, yaw) if self.goal_heading else (x, y))
        except InputError as err:
            self.port.log("warn", f"push_controller: goal refused: {err}")

    def on_push_goal(self, msg) -> None:
        try:
            goal = goal_of_point(msg)
            if self.loop.goal is None or not np.allclose(goal, self.loop.goal[0:2]):  # not our own echo
                self.set_goal(goal)
        except InputError as err:
            self.port.log("warn", f"push_controller: goal refused: {err}")

    def on_costmap(self, msg) -> None:
        from mobipush.ros.corridor_service import costmap_from_occupancy

        values, grid = grid_of(msg)
        with self.lock:
            problem = use_costmap(self.loop.controller, costmap_from_occupancy(values, grid), self.device)
        if problem:
            self.port.log("error", f"push_controller: {problem}", throttle=60.0)

    def on_state(self, msg) -> None:
        received = time.perf_counter()
        with self.lock:
            if not self.active or self.loop is None:
                return
            now = self.port.now()
            try:
                state, health = push_state_of(msg)
            except ValueError as err:
                self.port.log("error", f"push_controller: {err}", throttle=5.0)
                return
            acting, acting_cpu = time.perf_counter(), time.thread_time()
            out = self.loop.on_state(state, now, health.stale)
            acted, act_cpu = time.perf_counter(), time.thread_time() - acting_cpu
            if out.command is not None:
                self.cmd_pub.publish(self.command_msg(out.command, now))
            latency = time.perf_counter() - received
            if out.status == "running":
                self._last_act_ms = (acted - acting) * 1e3
                self.latency.add(latency, acted - acting, state.time, self.port.now() - state.time, act_cpu)
            planner = getattr(self.loop.controller, "planned_path", None)
            plan = planner() if planner is not None and out.status == "running" else None
            self.report(out, now, latency)
            goal = self.loop.goal
        if plan is not None:
            self.path_pub.publish(path_msg(self.port, plan[:, 2:4], now))
        self.show(state, goal, plan, now)

    def show(self, state: PushState, goal, plan, now: float) -> None:
        """Markers (when someone watches) and the live view."""
        if goal is None:
            return
        if self.marker_pub.subscribers():
            from mobipush.ros.markers import push_markers, sampled_object_paths
            from mobipush.spec.objects import parse_object_spec

            samples = sampled_object_paths(self.loop.controller) if plan is not None else None
            from mobipush.spec.robots import parse_robot_spec

            self.marker_pub.publish(push_markers(self.port, now, state, goal,
                                                 parse_object_spec(self.port.param("obj", "box", str)),
                                                 robot=parse_robot_spec(self.port.param("robot", "husky", str)).geometry,
                                                 plan=None if plan is None else plan[:, 2:4], samples=samples))
        if self.view is not None:
            corridor = getattr(getattr(self.loop.controller, "planner", None), "corridor", None)
            self.view.show(state, goal, plan=plan[:, 2:4] if plan is not None else None,
                           guide=corridor.guide if corridor is not None else None)

    def on_watchdog(self) -> None:
        with self.lock:
            if not self.active or self.loop is None:
                return
            now = self.port.now()
            out = self.loop.watchdog(now)
            if out.command is not None:
                self.cmd_pub.publish(self.command_msg(out.command, now))
                self.report(out, now)

    def on_heartbeat(self) -> None:
        with self.lock:
            if self.loop is None:
                return
            self.publish_status(force=True)
            self.diag_pub.publish(self.diagnostics(self.port.now()))

    # ------------------------------------------------------------------ outputs
    def command_msg(self, command, now: float | None = None):
        return twist_msg(self.port, command, self.stamped, self.port.now() if now is None else now)

    def report(self, out: LoopOutput, now: float, latency: float | None = None) -> None:
        self.publish_status()
        if out.command is not None:
            info = {k: v for k, v in out.info.items() if isinstance(v, int | float)}
            self.json_diag_pub.publish(json_msg(self.port, {
                "time": now, "status": out.status, "reason": out.reason, "command": out.command.tolist(),
                "latency": latency, "info": info, "warnings": self.loop.warnings}))

    def publish_status(self, force: bool = False) -> None:
        """``push_status`` on a change of state, goal or stop reason (and at 1 Hz with ``force``)."""
        status = push_status(self.loop, self.controller_name)
        key = (status["state"], tuple(status["goal"] or ()), status["stop_reason"])
        if force or key != self._last_status:
            self._last_status = key
            self.status_pub.publish(json_msg(self.port, status))

    def diagnostics(self, now: float):
        """The controller's ``DiagnosticArray``: OK while pushing or idle, WARN on a stale state, ERROR on a
        failure."""
        array = self.port.msg("diagnostic_msgs/DiagnosticArray")()
        array.header.stamp = self.port.stamp(now)
        entry = self.port.msg("diagnostic_msgs/DiagnosticStatus")()
        status = push_status(self.loop, self.controller_name)
        entry.level = {"stale": b"\x01", "failed": b"\x02"}.get(status["state"], b"\x00")
        if self.port.ros_version == 1:
            entry.level = entry.level[0]
        entry.name, entry.hardware_id = "mobipush: push_controller", "push_controller"
        entry.message = status["state"] + (f" ({status['stop_reason']})" if status["stop_reason"] else "")
        state = self.loop.state
        values = {"state": status["state"], "controller": self.controller_name,
                  "state_age_s": "" if state is None else f"{now - state.time:.3f}",
                  "step_ms": "" if self._last_act_ms is None else f"{self._last_act_ms:.1f}",
                  "warnings": json.dumps(self.loop.warnings, sort_keys=True)}
        terms = self.loop.controller.diagnostics.cost_terms or {}  # the chosen plan's cost, term by term
        values.update({f"cost.{name}": f"{value:.6g}" for name, value in terms.items()})
        kv = self.port.msg("diagnostic_msgs/KeyValue")
        entry.values = [kv(key=k, value=str(v)) for k, v in values.items()]
        array.status = [entry]
        return array

