"""``mobipush ros-lab``: the simulated lab and the robot's stack as separate processes, serving goals from any
ROS client on the machine until Ctrl-C (then every process is stopped by its PID, within 5 s)."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from mobipush.core.episode import DEFAULT_ARRIVAL_RADIUS, checked_arrival_radius
from mobipush.errors import InputError

STOP_GRACE = 3.0
"""Seconds the nodes get to stop cleanly after Ctrl-C before they are killed."""


def cpu_pinning(pin: bool) -> dict[str, str]:
    """The plans' ``controller_cpus`` and ``lab_cpus``: the first CPU this process may use for the controller
    alone, the others for the rest; empty without ``pin``."""
    if not pin:
        return {}
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        raise InputError(f"pinning the controller needs two or more CPUs; this process may use {len(cpus)}")
    return {"controller_cpus": str(cpus[0]), "lab_cpus": ",".join(map(str, cpus[1:]))}


@contextmanager
def stop_requests():
    """An event set by Ctrl-C (SIGINT) or SIGTERM while the block runs, instead of an exception raised wherever the
    main thread happens to be (an interrupt inside ``Popen.poll`` can leave its lock held, and every later wait on
    that process then hangs); the previous handlers come back afterwards."""
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def check_ros2_options(ros: int, robot: str = "husky", arrival_radius: float = DEFAULT_ARRIVAL_RADIUS,
                       goal_heading: bool = False) -> float:
    """The checked arrival radius; InputError for an option that only reaches the nodes over ROS 2 (a robot spec
    other than the Husky, an arrival radius other than the default, goal headings) asked of ROS 1."""
    arrival_radius = checked_arrival_radius(arrival_radius)
    if ros == 1:
        if robot != "husky":
            raise InputError(f"robot {robot!r}: robot specs reach the nodes over ROS 2 (--ros 2); ROS 1 runs the Husky")
        if arrival_radius != DEFAULT_ARRIVAL_RADIUS:
            raise InputError(f"arrival_radius={arrival_radius:g}: an arrival radius reaches the nodes over ROS 2 "
                             f"(--ros 2); ROS 1 runs the default {DEFAULT_ARRIVAL_RADIUS:g} m")
        if goal_heading:
            raise InputError("goal_heading: a goal heading reaches the nodes over ROS 2 (--ros 2)")
    return arrival_radius


def run_ros_lab(ros: int = 2, scene: str = "", seed: int = 0, controller: str = "mppi", obj: str = "box",
                samples: int = 256, profile: str = "sim", out: str | Path = "mobipush-ros-lab",
                record: str | Path | None = None, domain_id: int | None = None, pin_cpus: bool = False,
                robot: str = "husky", arrival_radius: float = DEFAULT_ARRIVAL_RADIUS, goal_heading: bool = False,
                say: Callable[[str], None] = print) -> None:
    """Run until Ctrl-C (KeyboardInterrupt, after every process has stopped) or until a node fails (RuntimeError).
    ``pin_cpus``: the controller on the first CPU of this process alone, the other nodes on the rest;
    ``arrival_radius`` [m]: each push ends once the object is that close to its goal (ROS 2); ``goal_heading``:
    ``goal_pose``'s heading is a pose goal's (ROS 2, the MPPI)."""
    arrival_radius = check_ros2_options(ros, robot, arrival_radius, goal_heading)
    out = Path(out).resolve()
    args = dict(goal="", seed=seed, controller=controller, samples=samples, obj=obj, scene=scene, out=str(out),
                profile=profile, exit_when_saved="false", **cpu_pinning(pin_cpus))
    if ros == 2:
        from mobipush.ros.launch_plan import sim_lab_plan
        from mobipush.ros.stack2 import Ros2Stack

        stack = Ros2Stack(domain_id)
        plan = sim_lab_plan(record=str(Path(record).resolve()) if record else "", robot=robot,
                            arrival_radius="" if arrival_radius == DEFAULT_ARRIVAL_RADIUS else arrival_radius,
                            goal_heading=str(goal_heading).lower(), **args)
        where = (f"ROS 2, ROS_DOMAIN_ID={stack.domain_id}, "
                 f"ROS_AUTOMATIC_DISCOVERY_RANGE={stack.env['ROS_AUTOMATIC_DISCOVERY_RANGE']}")
        goal_hint = ("goal_pose (geometry_msgs/PoseStamped, frame world; RViz/Foxglove '2D Goal Pose') or "
                     "push_goal (geometry_msgs/PointStamped)")
    else:
        from mobipush.ros.stack import RosStack

        stack = RosStack()
        stack.start()
        plan = None
        where = f"ROS 1, ROS_MASTER_URI={stack.uri}"
        goal_hint = "goal_pose (geometry_msgs/PoseStamped) or push_goal (geometry_msgs/PointStamped)"
    try:
        with stop_requests() as stop:
            if plan is not None:
                procs = stack.launch(plan)
            else:
                launch_args = {k: v for k, v in args.items() if k != "goal"}
                procs = {"roslaunch": stack.launch("sim_lab.launch", serve_goals="true", **launch_args)}
            say(f"ros-lab: {where}; logs in {stack.log_dir}; episodes into {out}")
            say(f"ros-lab: send a goal on {goal_hint}; watch push_status. Ctrl-C stops.")
            while not stop.wait(0.2):
                for name, proc in procs.items():
                    if proc.poll() is not None:
                        raise RuntimeError(f"node {name} exited with {proc.returncode}; see "
                                           f"{stack.log_dir}/{name}.log")
    finally:
        if ros == 2:
            stack.stop(grace=STOP_GRACE)
        else:
            for proc in reversed(stack.processes):
                stack.terminate(proc, grace=STOP_GRACE)
            stack.processes.clear()
    raise KeyboardInterrupt  # every process has stopped: the command ends as after Ctrl-C
