"""Robot commands: ``ros-sim`` (a push over ROS on the simulated lab), ``ros-lab`` (the simulated lab serving goals
until Ctrl-C) and ``import-bag`` (recorded bags into the dataset format)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from mobipush.cli.app import command
from mobipush.cli.common import (
    MODEL_HELP,
    OBJECT_HELP,
    ROBOT_HELP,
    check_episode_options,
    on_interrupt,
    parse_xy,
    pushing_registry,
    report,
)
from mobipush.cli.run import GOAL_HELP
from mobipush.core.episode import DEFAULT_ARRIVAL_RADIUS, checked_arrival_radius
from mobipush.errors import BadInput


@command("ros-sim", "robot")
def ros_sim(
    goal: Annotated[str, typer.Option(metavar="X,Y", help=GOAL_HELP)],
    seed: Annotated[int, typer.Option(help="Seed of the Table 4.2 start, the world and the controller.")] = 0,
    controller: Annotated[str, typer.Option(metavar="NAME", help="mppi, adaptive (Krivic et al.), sac or a "
                                                                 "registered one.")] = "mppi",
    scene: Annotated[str | None, typer.Option(metavar="NAME|FILE", help="Push between the obstacles of a shipped "
                                                                        "scene or a scene file.")] = None,
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help=OBJECT_HELP)] = "box",
    samples: Annotated[int, typer.Option(help="MPPI samples K.")] = 256,
    model: Annotated[str, typer.Option(metavar="DIR|NAME|default|navigation", help=MODEL_HELP)] = "default",
    profile: Annotated[str, typer.Option(metavar="sim|real", help="Parameter profile: sim (0.5 m/s) or real "
                                                                  "(0.3 m/s).")] = "sim",
    out: Annotated[Path, typer.Option(metavar="DIR", help="The data saver's dataset folder (appended to).")] = Path(
        "mobipush-ros-sim"),
    rate: Annotated[float, typer.Option(help="Simulated seconds per wall-clock second, in [0.05, 20].")] = 1.0,
    timeout: Annotated[float | None, typer.Option(help="The episode's timeout [s] (default 30, 90 with a "
                                                       "scene).")] = None,
    corridor_from: Annotated[str, typer.Option(metavar="scan|map", help="With --scene: 'scan' maps the obstacles "
                                                                        "from the LiDAR in the corridor_planner node; "
                                                                        "'map' plans on the scene's map.")] = "map",
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP + " Over ROS 2.")] = "husky",
    pin_cpus: Annotated[bool, typer.Option("--pin-cpus", help="The controller node on CPU 0 alone, the lab's nodes "
                                                              "on the others (taskset).")] = False,
    ros: Annotated[int, typer.Option("--ros", metavar="1|2", help="2: ROS 2 Jazzy over DDS (a private domain); "
                                                                  "1: ROS 1 (a private roscore, legacy).")] = 1,
    arrival_radius: Annotated[float, typer.Option(metavar="M", help="Each push ends once the object is this close "
                                                                    "to its goal [m], in [0.005, 1.0]. Over ROS 2.")
    ] = DEFAULT_ARRIVAL_RADIUS,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object.")] = False,
) -> None:
    """Push once over ROS on the simulated lab (the nodes of Figure 4.8, sim_bridge for the robot)."""
    from mobipush.core import OBSTACLE_PROTOCOL, EpisodeProtocol, check_goal_reach
    from mobipush.spec.robot import limit_profile

    xy = parse_xy(goal)
    check_episode_options(seed, samples)
    if timeout is not None and not (math.isfinite(timeout) and 1.0 <= timeout <= 3600.0):
        raise BadInput(f"--timeout={timeout} must be in [1, 3600] s")
    if profile not in ("sim", "real"):
        raise BadInput(f"--profile {profile!r}: choose sim or real")
    if not (math.isfinite(rate) and 0.05 <= rate <= 20):
        raise BadInput(f"--rate={rate} must be in [0.05, 20]")
    if corridor_from not in ("scan", "map"):
        raise BadInput(f"--corridor-from {corridor_from!r}: choose scan or map")
    if ros not in (1, 2):
        raise BadInput(f"--ros {ros}: choose 1 or 2")
    checked_arrival_radius(arrival_radius, "--arrival-radius")
    default_timeout = (OBSTACLE_PROTOCOL if scene is not None else EpisodeProtocol()).timeout
    check_goal_reach(xy, limit_profile(profile).v_max, timeout or default_timeout)
    pushing_registry(controller)
    if scene is not None:
        from mobipush.planning import plan_corridor, scene_costmap
        from mobipush.spec.scenes import load_scene

        plan_corridor(scene_costmap(load_scene(scene)), (0.0, 0.0), xy)  # an unreachable goal is refused here
    from mobipush.spec.objects import parse_object_spec

    parse_object_spec(obj)
    from mobipush.ros.sim_push import run_ros_sim

    with on_interrupt(f"the episodes saved so far in {out}; every ROS process was stopped"):
        run = run_ros_sim(xy, out, seed=seed, controller=controller, scene=scene, obj=obj, samples=samples,
                          profile=profile, model=model, rate=rate, timeout=timeout,
                          corridor_from="scan" if corridor_from == "scan" else "", pin_cpus=pin_cpus, ros=ros,
                          robot=robot, arrival_radius=arrival_radius)
    summary = run.result.metrics() | {"episode": run.episode, "dataset": str(run.out)}
    summary["controller_latency"] = run.latency_summary()
    report(summary, as_json)


@command("ros-lab", "robot")
def ros_lab(
    ros: Annotated[int, typer.Option("--ros", metavar="1|2", help="2: ROS 2 Jazzy over DDS; 1: ROS 1 (a roscore "
                                                                  "on a free port, legacy).")] = 2,
    scene: Annotated[str | None, typer.Option(metavar="NAME|FILE", help="The lab's obstacles: a shipped scene or a "
                                                                        "scene file.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the start layout, the world and the controller.")] = 0,
    controller: Annotated[str, typer.Option(metavar="NAME", help="mppi, adaptive, sac or a registered one.")] = "mppi",
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help=OBJECT_HELP)] = "box",
    samples: Annotated[int, typer.Option(help="MPPI samples K.")] = 256,
    profile: Annotated[str, typer.Option(metavar="sim|real", help="Parameter profile.")] = "sim",
    out: Annotated[Path, typer.Option(metavar="DIR", help="The data saver's dataset folder (appended to).")] = Path(
        "mobipush-ros-lab"),
    record: Annotated[Path | None, typer.Option(metavar="BAG", help="Record the whole session into this bag (ROS 2: "
                                                                    "a rosbag2 folder in MCAP storage).")] = None,
    domain_id: Annotated[int | None, typer.Option(help="ROS_DOMAIN_ID (ROS 2; default: yours, else 0).")] = None,
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP + " Over ROS 2.")] = "husky",
    pin_cpus: Annotated[bool, typer.Option("--pin-cpus", help="The controller node on CPU 0 alone, the lab's nodes "
                                                              "on the others (taskset), as on a robot's computer.")]
    = False,
    arrival_radius: Annotated[float, typer.Option(metavar="M", help="Each push ends once the object is this close "
                                                                    "to its goal [m], in [0.005, 1.0]. Over ROS 2.")
    ] = DEFAULT_ARRIVAL_RADIUS,
    goal_heading: Annotated[bool, typer.Option("--goal-heading", help="Take goal_pose's heading too: the object "
                                                                      "must arrive turned to it (within 10 deg; the "
                                                                      "MPPI). Over ROS 2.")] = False,
) -> None:
    """The simulated lab and the robot's stack, serving goals until Ctrl-C: send ``goal_pose`` (RViz's or
    Foxglove's "2D Goal Pose", frame world) or ``push_goal``, and watch ``push_status``."""
    from mobipush.ros.lab import run_ros_lab

    if ros not in (1, 2):
        raise BadInput(f"--ros {ros}: choose 1 or 2")
    if profile not in ("sim", "real"):
        raise BadInput(f"--profile {profile!r}: choose sim or real")
    checked_arrival_radius(arrival_radius, "--arrival-radius")
    check_episode_options(seed, samples)
    pushing_registry(controller)
    from mobipush.spec.objects import parse_object_spec

    parse_object_spec(obj)
    if scene is not None:
        from mobipush.spec.scenes import load_scene

        load_scene(scene)
    with on_interrupt(f"the episodes saved in {out}; every ROS process was stopped"):
        run_ros_lab(ros=ros, scene=scene or "", seed=seed, controller=controller, obj=obj, samples=samples,
                    profile=profile, out=out, record=record, domain_id=domain_id, pin_cpus=pin_cpus, robot=robot,
                    arrival_radius=arrival_radius, goal_heading=goal_heading, say=typer.echo)


@command("import-bag", "robot")
def import_bag(
    bags: Annotated[list[Path], typer.Argument(help="Bags, one episode each: ROS 1 .bag files, ROS 2 bag folders "
                                                    "(sqlite3 or MCAP storage), or bare .mcap / .db3 files.")],
    out: Annotated[Path, typer.Option(metavar="DIR", help="Dataset folder: new, empty, or a dataset to append "
                                                          "to.")],
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help="Object spec of the pushed object.")] = "box",
    limits: Annotated[str, typer.Option(metavar="real|sim", help="Limit profile the robot ran under (commands "
                                                                 "outside it are reported).")] = "real",
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP)] = "husky",
    robot_topic: Annotated[str, typer.Option(help="Robot pose topic: PoseStamped, PoseWithCovarianceStamped, "
                                                  "Odometry, TransformStamped or a custom pose message.")] = (
        "/mocap_node/robot/pose"),
    object_topic: Annotated[str, typer.Option(help="Object pose topic (as --robot-topic).")] = "/mocap_node/object/pose",
    robot_frame: Annotated[str | None, typer.Option(help="Read the robot's pose from TF (/tf, /tf_static): its "
                                                         "frame.")] = None,
    object_frame: Annotated[str | None, typer.Option(help="... and the object's frame.")] = None,
    world_frame: Annotated[str | None, typer.Option(help="The TF frame the poses are taken in (default: the root "
                                                         "of each chain).")] = None,
    cmd_topic: Annotated[str, typer.Option(help="Command topic: Twist or TwistStamped.")] = "/cmd_vel",
    commands: Annotated[str, typer.Option(metavar="HOW", help="topic, or 'measured': no command topic; take the "
                                                                         "robot's measured velocity (marked in the "
                                                                         "manifest).")] = "topic",
    up_axis: Annotated[str, typer.Option(metavar="z|y", help="The world's up axis (Motive streams Y-up).")] = "z",
    clock: Annotated[str, typer.Option(metavar="align|refuse", help="Topics whose clocks disagree (simulated vs "
                                                                    "wall time, unsynchronised PCs): shift them "
                                                                    "onto the recorder's clock, or refuse.")] = "align",
    distro: Annotated[str, typer.Option(metavar="NAME", help="Message definitions for ROS 2 bags that do not store "
                                                             "theirs: jazzy, humble, iron, foxy.")] = "jazzy",
    typedefs: Annotated[list[Path] | None, typer.Option(metavar="FILE.msg", help="A custom message definition, "
                                                                             "PACKAGE/msg/TYPE.msg (repeat).")] = None,
    allow_duplicate: Annotated[bool, typer.Option("--allow-duplicate", help="Import a bag already in the "
                                                                            "dataset again.")] = False,
    position_std: Annotated[float, typer.Option(help="Mocap position noise for the UKF [m].")] = 0.002,
    angle_std: Annotated[float, typer.Option(help="Mocap angle noise for the UKF [rad].")] = 0.005,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON object.")] = False,
) -> None:
    """Turn recorded bags of poses and commands into the dataset format, ready for `mobipush train`: one time base
    for every topic, UKF velocities, 10 Hz rows, and a report of what each step kept and dropped."""
    from mobipush.ros.bags import BagTopics, ImportConfig, import_bags

    config = ImportConfig(topics=BagTopics(robot_topic, object_topic, cmd_topic, robot_frame, object_frame, world_frame),
                          obj=obj, limits=limits, robot=robot, position_std=position_std, angle_std=angle_std,
                          commands=commands,
                          up_axis=up_axis, clock=clock, distro=distro, typedefs=tuple(map(str, typedefs or ())),
                          allow_duplicate=allow_duplicate)
    manifest = import_bags(bags, out, config)
    for item in manifest["reports"]:
        for warning in item["warnings"]:
            typer.echo(f"warning: {item['bag']}: {warning}", err=True)
    report({"dataset": str(out), "episodes": manifest["episodes"], "samples": manifest["samples"],
            "imported": len(bags), "rows_passing_filters": manifest["rows_passing_filters"],
            "reports": manifest["reports"]} if as_json else
           {"dataset": str(out), "episodes": manifest["episodes"], "samples": manifest["samples"],
            "imported": len(bags), "rows_passing_filters": manifest["rows_passing_filters"],
            "time_bases": "; ".join(", ".join(f"{k} {v}" for k, v in r["time_bases"].items()) for r in manifest["reports"]),
            "dropped": "; ".join(f"{r['steps']['dropped_tracking_gaps']} gap ticks, {r['steps']['dropped_no_contact']} "
                                 f"off contact, {r['steps']['dropped_spikes']} spikes" for r in manifest["reports"])},
           as_json)
