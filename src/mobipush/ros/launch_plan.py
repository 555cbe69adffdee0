"""Which ROS 2 nodes a lab runs, with which parameters and remaps: one description for both ways of starting it.

``mobipush ros-lab --ros 2`` and ``mobipush ros-sim --ros 2`` start :func:`lab_plan`'s nodes as processes
(:class:`~mobipush.ros.stack2.Ros2Stack`); the shipped ``launch/sim_lab.launch.py`` and ``launch/lab.launch.py``
(for labs with a full ROS 2 install and ``ros2 launch``) build their ``launch_ros`` nodes from the same plan, and
a test checks that both give the same nodes, parameters and remaps.

Parameters come from the profile (``config/ros2/PROFILE.yaml``, ``node: ros__parameters:``), then a lab's own
YAML (``params``), then the plan's overrides (seed, goal, controller, ...), in that order: later wins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from mobipush.core.episode import checked_arrival_radius
from mobipush.errors import InputError
from mobipush.spec.robots import parse_robot_spec

PROFILES = ("sim", "real")

SIM_LAB_ARGUMENTS = {
    "profile": "sim", "goal": "3,0", "seed": "0", "controller": "mppi", "samples": "256", "model": "default",
    "obj": "box", "scene": "", "out": "ros-data", "rate": "1.0", "timeout": "", "exit_when_saved": "false",
    "latency_log": "", "corridor_from": "", "record": "", "params": "", "threads": "", "frame_log": "",
    "controller_cpus": "", "lab_cpus": "", "robot": "husky", "arrival_radius": "", "goal_heading": "false",
}
"""``sim_lab.launch.py``'s arguments and their defaults (strings, as launch arguments are)."""

LAB_ARGUMENTS = {
    "profile": "real", "robot_pose": "/mocap_node/robot/pose", "object_pose": "/mocap_node/object/pose",
    "cmd_vel": "cmd_vel", "controller": "", "model": "", "obj": "", "out": "~/mobipush-data", "record": "",
    "params": "", "controller_cpus": "", "lab_cpus": "", "robot": "husky",
}
"""``lab.launch.py``'s arguments (the real robot: your mocap's topics and the base's command topic; ``controller_cpus``
and ``lab_cpus``: ``taskset`` CPU lists that give the controller a core of its own, e.g. ``0`` and ``1-3``)."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of a plan.

    Attributes:
        name: the node's name, which is also its logic's (:data:`~mobipush.ros.nodes.NODES`).
        parameters: overrides over the parameter files.
        remaps: ``(from, to)`` topic remaps.
        cpus: a ``taskset`` CPU list for the process ("" leaves it to the OS).
    """

    name: str
    parameters: dict = field(default_factory=dict)
    remaps: tuple[tuple[str, str], ...] = ()
    cpus: str = ""

    def __post_init__(self) -> None:  # an empty string means "unset": the parameter files' value stands
        object.__setattr__(self, "parameters", {k: v for k, v in self.parameters.items() if v != ""})


@dataclass(frozen=True)
class LaunchPlan:
    """The nodes to start, the parameter files every node reads (in order) and which node ends the run."""

    nodes: tuple[NodeSpec, ...]
    parameter_files: tuple[Path, ...]
    exits_with: str | None = None


def config_dir() -> Path:
    from importlib.resources import files

    return Path(str(files("mobipush.ros") / "mobipush_ros" / "config" / "ros2"))


def profile_file(profile: str) -> Path:
    if profile not in PROFILES:
        raise InputError(f"profile {profile!r} must be one of {', '.join(PROFILES)}")
    return config_dir() / f"{profile}.yaml"


def _flag(value) -> bool:
    if isinstance(value, bool):
        return value
    if str(value).lower() in ("true", "1", "yes"):
        return True
    if str(value).lower() in ("false", "0", "no", ""):
        return False
    raise InputError(f"{value!r} is not true or false")


def _number(value, name: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}={value!r} is not a number") from None


def _files(profile: str, params: str) -> tuple[Path, ...]:
    files = [profile_file(profile)]
    if params:
        path = Path(params).expanduser()
        if not path.is_file():
            raise InputError(f"parameter file {path} does not exist")
        files.append(path)
    return tuple(files)


def _robot_parameter(robot: str) -> dict:
    """The nodes' ``robot`` parameter (none for the Husky, the nodes' default)."""
    return {} if robot == "husky" else {"robot": robot}


def sim_lab_plan(profile="sim", goal="3,0", seed="0", controller="mppi", samples="256", model="default",
                 obj="box", scene="", out="ros-data", rate="1.0", timeout="", exit_when_saved="false",
                 latency_log="", corridor_from="", record="", params="", threads="", frame_log="",
                 controller_cpus: str = "", lab_cpus: str = "", robot: str = "husky",
                 arrival_radius: str | float = "", goal_heading: str | bool = "false") -> LaunchPlan:
    """The simulated lab: ``sim_bridge`` in place of the robot and the mocap, and the nodes of the robot.
    ``robot``: the robot spec every node is given (parameter ``robot``; :mod:`mobipush.spec.robots`).

    Every argument may be a string (as launch arguments are). ``goal`` "X,Y" (or empty: ``mobipush ros-lab``,
    goals from clients; the world starts as for (3, 0)); ``timeout`` empty: 30 s, 90 s with a scene;
    ``exit_when_saved``: the run ends once the data saver has saved one episode; ``corridor_from`` ``scan`` or
    ``scene`` runs the corridor_planner node and the controller plans on its costmap; ``arrival_radius`` [m]
    (empty: the shared stop's 0.09 m) ends each push once the object is that close to its goal;
    ``goal_heading``: ``goal_pose``'s heading is a pose goal's (the MPPI), not ignored.
    """
    seed, samples, rate = int(seed), int(samples), float(rate)
    if not (math.isfinite(rate) and 0.05 <= rate <= 20):
        raise InputError(f"rate={rate} must be in [0.05, 20]")
    timeout = float(timeout) if str(timeout) != "" else (90.0 if scene else 30.0)
    if corridor_from not in ("", "scan", "scene") or (corridor_from and not scene):
        raise InputError(f"corridor_from={corridor_from!r} must be '', 'scan' or 'scene', and needs a scene")
    parse_robot_spec(robot)
    if str(arrival_radius) != "":
        arrival_radius = checked_arrival_radius(_number(arrival_radius, "arrival_radius"))
    sim = {"use_sim_time": True, **_robot_parameter(robot)}
    nodes = [
        NodeSpec("sim_bridge", {"goal": goal or "3,0", "seed": seed, "obj": obj, "scene": scene, "rate": rate,
                                "frame_log": frame_log, **_robot_parameter(robot)}, cpus=lab_cpus),
        NodeSpec("state_estimator", {**sim, "obj": obj}, cpus=lab_cpus),
        NodeSpec("push_controller", {**sim, "goal": goal, "seed": seed, "controller": controller, "samples": samples,
                                     "model": model, "obj": obj, "scene": "" if corridor_from else scene,
                                     "timeout": timeout, "latency_log": latency_log,
                                     **({"arrival_radius": arrival_radius} if str(arrival_radius) else {}),
                                     **({"goal_heading": True} if _flag(goal_heading) else {}),
                                     **({"threads": str(threads)} if str(threads) else {}),
                                     **({"costmap_topic": "costmap"} if corridor_from else {})}, cpus=controller_cpus),
    ]
    if corridor_from:
        nodes.append(NodeSpec("corridor_planner", {**sim, "source": corridor_from, "scene": scene}, cpus=lab_cpus))
    nodes.append(NodeSpec("data_saver", {**sim, "out": out, "seed": seed, "obj": obj, "scene": scene,
                                         "exit_when_saved": _flag(exit_when_saved), "record": record}, cpus=lab_cpus))
    return LaunchPlan(tuple(nodes), _files(profile, params), "data_saver" if _flag(exit_when_saved) else None)


def lab_plan(profile="real", robot_pose="/mocap_node/robot/pose", object_pose="/mocap_node/object/pose",
             cmd_vel="cmd_vel", controller="", model="", obj="", out="~/mobipush-data", record="",
             params="", controller_cpus="", lab_cpus="", robot="husky") -> LaunchPlan:
    """The real lab: the state estimator, the push controller and the data saver; your mocap driver and the
    base's driver run elsewhere. Empty ``controller``, ``model``, ``obj``: the parameter files' values; CPU lists
    pin the controller and the other two nodes (``taskset``; a 10 Hz controller with a core of its own missed no
    deadline in ``results/ros2/latency.json``)."""
    remaps = tuple((a, b) for a, b in (("/mocap_node/robot/pose", robot_pose), ("/mocap_node/object/pose", object_pose),
                                       ("cmd_vel", cmd_vel)) if a != b)
    own = {**{k: v for k, v in (("controller", controller), ("model", model), ("obj", obj)) if v},
           **_robot_parameter(robot)}
    parse_robot_spec(robot)
    shape = {**({"obj": obj} if obj else {}), **_robot_parameter(robot)}
    nodes = (NodeSpec("state_estimator", shape, remaps, cpus=lab_cpus),
             NodeSpec("push_controller", own, remaps, cpus=controller_cpus),
             NodeSpec("data_saver", {"out": str(Path(out).expanduser()), "record": record, **shape}, remaps,
                      cpus=lab_cpus))
    return LaunchPlan(nodes, _files(profile, params))


def ros_args(spec: NodeSpec, files: tuple[Path, ...]) -> list[str]:
    """The ``--ros-args`` a process of ``spec`` gets: node name, parameter files, overrides, remaps (what
    ``launch_ros`` passes for the same node)."""
    import json

    args = ["--ros-args", "-r", f"__node:={spec.name}"]
    for path in files:
        args += ["--params-file", str(path)]
    for key, value in spec.parameters.items():
        args += ["-p", f"{key}:={json.dumps(value)}"]
    for source, target in spec.remaps:
        args += ["-r", f"{source}:={target}"]
    return args


def launch_nodes(plan: LaunchPlan, node_type) -> list:
    """``launch_ros.actions.Node``s (``node_type``) of ``plan``, for the shipped ``*.launch.py`` files: the
    ``mobipush-ros2`` executable with the node's name, the parameter files then the overrides, and the remaps
    (what :func:`ros_args` gives the launcher's processes); a node with CPUs is started under ``taskset``."""
    return [node_type(executable="mobipush-ros2", arguments=[spec.name], name=spec.name, output="screen",
                      parameters=[*map(str, plan.parameter_files), spec.parameters], remappings=list(spec.remaps),
                      **({"prefix": f"taskset -c {spec.cpus}"} if spec.cpus else {}))
            for spec in plan.nodes]
