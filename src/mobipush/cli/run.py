"""Commands that run a push: ``demo``, ``push``, ``plan``, ``world-info``."""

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
    check_device,
    check_episode_options,
    check_folder_of,
    emit_json,
    parse_goal,
    parse_xy,
    pushing_registry,
    report,
)
from mobipush.cli.readable import summary_lines
from mobipush.errors import BadInput

GOAL_HELP = ("Goal X,Y of the object in the world frame, in metres; at most 0.8 x v_max x timeout from the start "
             "(12 m with the sim limits).")
POSE_GOAL_HELP = (GOAL_HELP + " X,Y,YAW_DEG asks for the object's heading too (free space, the MPPI): success then "
                  "needs it within 10 degrees.")


def _check_video_path(video: Path | None) -> None:
    if video is None:
        return
    from mobipush.viz.video import VIDEO_SUFFIXES

    if video.suffix.lower() not in VIDEO_SUFFIXES:
        raise BadInput(f"--video {video}: the name must end in {' or '.join(VIDEO_SUFFIXES)}")
    check_folder_of("--video", video)


@command("demo", "run")
def demo(
    out: Annotated[Path, typer.Option(metavar="DIR", help="Folder for the picture, the metrics and the video.")] = Path(
        "mobipush-demo"),
    seed: Annotated[int, typer.Option(help="Seed of the initial conditions.")] = 0,
    samples: Annotated[int | None, typer.Option(help="MPPI samples K (default: the controller's 256).")] = None,
    scripted: Annotated[bool, typer.Option("--scripted", help="Run the scripted straight push instead (no model).")] = False,
    scene: Annotated[str | None, typer.Option(metavar="NAME|FILE",
                                              help="Push to this scene's goals between its obstacles instead.")] = None,
    device: Annotated[str, typer.Option(metavar="cpu|cuda", help="The controller's torch device.")] = "cpu",
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP + " The MPPI plans with that "
                                                                                    "robot's shipped model.")] = "husky",
    video: Annotated[bool, typer.Option("--video", help="Also film the pushes into DIR/demo.mp4.")] = False,
    gif: Annotated[bool, typer.Option("--gif", help="Also film the pushes into DIR/demo.gif (half size).")] = False,
    goal: Annotated[list[str] | None, typer.Option(metavar="X,Y[,YAW]", help="Push to this goal instead "
                                                   "(repeatable); X,Y,YAW_DEG asks for the heading too.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object.")] = False,
) -> None:
    """The main job: MPPI pushes the thesis box to the six goals of Figure 4.6."""
    check_episode_options(seed, samples)
    check_device(device)
    from mobipush.spec.robots import parse_robot_spec

    parse_robot_spec(robot)  # a bad spec is refused before anything runs
    if scripted:
        if robot != "husky":
            raise BadInput("--scripted pushes with the Husky; --robot needs the MPPI demo")
        from mobipush.demo import run_scripted_demo

        report(run_scripted_demo(out, seed=seed), as_json)
        return
    from mobipush.core.episode import goal_label
    from mobipush.demo import run_demo

    if scene is not None:
        from mobipush.spec.scenes import load_scene

        load_scene(scene)  # a bad scene is refused before anything runs
    videos = tuple(kind for kind, wanted in (("mp4", video), ("gif", gif)) if wanted)

    def say(r) -> None:
        heading = f", yaw error {r.yaw_error:.1f} deg" if len(r.goal) == 3 else ""
        typer.echo(f"goal {goal_label(r.goal)}: {r.stop_reason}, accuracy {r.accuracy:.3f} m{heading}, "
                   f"pushing time {r.time:.1f} s")

    goals = tuple(parse_goal(g) for g in goal) if goal else None
    results, table = run_demo(out, seed=seed, samples=samples, scene=scene, videos=videos,
                              progress=None if as_json else say, device=device, robot=robot, goals=goals)
    files = {"picture": str(out / "demo.png")} | {f"video_{kind}": str(out / f"demo.{kind}") for kind in videos}
    if as_json:
        emit_json({"episodes": [r.metrics() for r in results], "out": str(out)} | files)
    else:
        typer.echo(table)
        for line in summary_lines(files):
            typer.echo(line)


@command("push", "run")
def push(
    goal: Annotated[str, typer.Option(metavar="X,Y[,YAW]", help=POSE_GOAL_HELP)],
    controller: Annotated[str, typer.Option(metavar="NAME", help="mppi, adaptive (Krivic et al.), sac or a "
                                                                 "registered one.")] = "mppi",
    seed: Annotated[int, typer.Option(help="Seed of the Table 4.2 initial condition and the world.")] = 0,
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help=OBJECT_HELP)] = "box",
    model: Annotated[str, typer.Option(metavar="DIR|NAME|default|navigation", help=MODEL_HELP)] = "default",
    samples: Annotated[int | None, typer.Option(help="MPPI samples K (default: the controller's 256).")] = None,
    policy: Annotated[str, typer.Option(metavar="DIR|default", help="SAC policy folder.")] = "default",
    device: Annotated[str, typer.Option(metavar="cpu|cuda", help="The controller's torch device.")] = "cpu",
    limits: Annotated[str, typer.Option(metavar="sim|real", help="Limit profile (Table 4.3).")] = "sim",
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP)] = "husky",
    scene: Annotated[str | None, typer.Option(metavar="NAME|FILE", help="Push between the obstacles of a shipped "
                                                                        "scene or a scene file.")] = None,
    plot: Annotated[Path | None, typer.Option(metavar="FILE.png", help="Draw the episode (Figure 5.3 style).")] = None,
    video: Annotated[Path | None, typer.Option(metavar="FILE.mp4|FILE.gif", help="Film the push: top-down and chase "
                                                                                "views, goal and plan drawn in.")] = None,
    live: Annotated[bool, typer.Option("--live", help="Stream the push to Foxglove (ws://127.0.0.1:PORT), in real "
                                                      "time.")] = False,
    live_port: Annotated[int, typer.Option(help="Port of the live view's WebSocket server.")] = 8765,
    mcap: Annotated[Path | None, typer.Option(metavar="FILE.mcap", help="Record the live view's scene into this "
                                                                        "MCAP file.")] = None,
    fault: Annotated[list[str] | None, typer.Option(metavar="KEY=VALUE", help="A fault of a real lab, repeatable, "
                                                    "e.g. latency=0.1 or dropout=0.1,0.3: pose_noise (m, deg), "
                                                    "dropout (rate, max burst s), latency (s), friction_patch, "
                                                    "mass, friction (factors), shove (N s).")] = None,
    arrival_radius: Annotated[float, typer.Option(metavar="M", help="The push ends once the object is this close "
                                                                    "to the goal [m], in [0.005, 1.0] (the MPPI "
                                                                    "stops pushing there).")] = 0.09,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object.")] = False,
) -> None:
    """Run one pushing episode under the protocol of design.md section 2."""
    from mobipush.core import (
        DEFAULT_ARRIVAL_RADIUS,
        EpisodeProtocol,
        arrival_stop,
        check_goal_reach,
        checked_arrival_radius,
    )
    from mobipush.core.episode import pose_goal
    from mobipush.experiments import run_episode
    from mobipush.experiments.episode import FirstCorridor, all_observers
    from mobipush.faults import FaultConfig
    from mobipush.registry import ControllerRequest
    from mobipush.world import Scenario

    asked = parse_goal(goal)
    xy = asked[0:2]
    check_episode_options(seed, samples)
    if len(asked) == 3 and scene is not None:
        raise BadInput(f"--goal {goal}: a goal heading is planned in free space only; give X,Y with --scene")
    if not 1 <= live_port <= 65535:
        raise BadInput(f"--live-port={live_port} must be in 1..65535")
    check_folder_of("--mcap", mcap)
    check_folder_of("--plot", plot)
    _check_video_path(video)
    check_device(device)
    checked_arrival_radius(arrival_radius, "--arrival-radius")
    stop = arrival_stop(arrival_radius)
    costmap = corridor = None
    protocol = EpisodeProtocol(**stop)
    obstacles = ()
    if scene is not None:
        from mobipush.planning import plan_corridor, scene_costmap
        from mobipush.spec.scenes import load_scene

        scene_spec = load_scene(scene)
        obstacles, protocol = scene_spec.obstacles, EpisodeProtocol(timeout=scene_spec.timeout, **stop)
        costmap = scene_costmap(scene_spec)
        corridor = plan_corridor(costmap, (0.0, 0.0), xy)  # refuses a goal off the map, in an obstacle, unreachable
    faults = FaultConfig.parse(fault or [])
    scenario = Scenario(obj=obj, limits=limits, obstacles=obstacles, faults=faults if faults.active else None,
                        robot=robot)
    _ = scenario.physical_spec  # a mass or friction factor that leaves the object's range is refused here
    check_goal_reach(xy, scenario.limit_profile.v_max, protocol.timeout)
    registry = pushing_registry(controller)
    request = ControllerRequest(limits=limits, obj=obj, robot=robot, seed=seed, model=model, samples=samples,
                                policy=policy, scene=scene, device=device,
                                arrival_radius=arrival_radius if arrival_radius != DEFAULT_ARRIVAL_RADIUS else None)
    ctrl = registry.build(controller, request)
    observers = []
    view = plans = None
    if live or mcap is not None:
        from mobipush.viz.live import LiveView

        view = LiveView(scenario.object_spec, scenario.robot, port=live_port if live else None,
                        mcap=str(mcap) if mcap else None)
        observers.append(_live_observer(view, ctrl, xy, corridor, real_time=live))
        if live:
            typer.echo(f"live view: open Foxglove and connect to ws://127.0.0.1:{view.port}", err=True)
    if video is not None:
        from mobipush.experiments.video import PlanLog

        plans = PlanLog(ctrl)
        observers.append(plans)
    first = FirstCorridor(ctrl, corridor)
    observers.append(first)
    try:
        result = run_episode(ctrl, pose_goal(asked), seed, scenario, protocol, name=controller,
                             observer=all_observers(*observers))
    finally:
        if view is not None:
            view.close()
    corridor = first.corridor
    if plot is not None:
        from mobipush.viz.experiments import plot_episodes

        plot_episodes([result], scenario.object_spec, plot, title=f"{controller}, seed {seed}"
                      + (f", scene {scene}" if scene else ""), obstacles=obstacles, corridor=corridor, costmap=costmap,
                      robot=scenario.robot)
    if video is not None:
        from mobipush.experiments.video import Clip, save_video

        save_video([Clip(result, plans.plans, corridor.guide if corridor is not None else None)], scenario, video)
    metrics = result.metrics()
    if "model" in registry.settings(controller, request, ctrl):  # which checkpoint a recipe (default) resolved to
        from mobipush.models.resolve import model_folder

        metrics["model"] = model_folder(model, obj, robot, limits).name
    if faults.active:
        metrics["faults"] = faults.to_dict() if as_json else faults.label()
    report(metrics, as_json)


def _live_observer(view, controller, goal, corridor, real_time: bool):
    """An episode observer that shows each state (with the controller's plan) and, live, keeps to real time."""
    import time

    from mobipush.core.protocols import PlansAhead
    from mobipush.experiments.episode import planner_corridor

    start = time.monotonic()

    def observe(_state, _command, next_state) -> None:
        plan = controller.planned_path() if isinstance(controller, PlansAhead) else None
        current = planner_corridor(controller) or corridor  # the corridor as replanned
        guide = current.guide if current is not None else None
        view.show(next_state, goal, plan=plan[:, 2:4] if plan is not None else None, guide=guide)
        if real_time:
            time.sleep(max(0.0, start + next_state.time - time.monotonic()))

    return observe


@command("plan", "run")
def plan(
    scene: Annotated[str, typer.Option(metavar="NAME|FILE", help="Shipped scene (clutter-turn, clutter-detour, "
                                                                 "clutter-gap, lab) or a scene TOML file.")],
    plot: Annotated[Path, typer.Option(metavar="FILE.png", help="Write Figure 4.2's five panels here.")],
    goal: Annotated[str | None, typer.Option(metavar="X,Y", help="Goal of the object [m] (default: the scene's "
                                                                 "first).")] = None,
    from_scan: Annotated[bool, typer.Option("--from-scan", help="Map from the robot's LiDAR scan, not the "
                                                                "scene.")] = False,
    seed: Annotated[int, typer.Option(help="Seed of the Table 4.2 start (robot pose of the scan).")] = 0,
    resolution: Annotated[float, typer.Option(help="Cell size [m], in [0.005, 0.5].")] = 0.05,
    heading: Annotated[float | None, typer.Option(metavar="RAD", help="The object's heading: the way round "
                                                                       "obstacles then follows it as the "
                                                                       "controller's does (default: the "
                                                                       "shortest way).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the plan's figures as one JSON object.")] = False,
) -> None:
    """Plan a pushing corridor (section 4.1.3): costmap, Voronoi grid, A* path, corridor."""
    import time

    import numpy as np

    from mobipush.control.corridor_cost import CorridorWeights
    from mobipush.planning import Costmap, build_corridor, plan_route, scene_grid, voronoi_graph
    from mobipush.spec.scenes import load_scene
    from mobipush.viz.planning import plot_planning

    scene_spec = load_scene(scene)
    if goal is not None:
        xy = parse_xy(goal)
    elif scene_spec.goals:
        xy = scene_spec.goals[0]
    else:
        raise BadInput(f"--goal: scene {scene_spec.name!r} has no goals; give one")
    if not (math.isfinite(resolution) and 0.005 <= resolution <= 0.5):
        raise BadInput(f"--resolution={resolution} must be in [0.005, 0.5] m")
    check_episode_options(seed, None)
    if heading is not None and not (math.isfinite(heading) and abs(heading) <= 2 * math.pi):
        raise BadInput(f"--heading={heading} must be an angle in [-2 pi, 2 pi] rad")
    check_folder_of("--plot", plot)
    grid = scene_grid(scene_spec.bounds, resolution)
    scan_points = unknown = None
    started = time.perf_counter()
    if from_scan:
        from mobipush.experiments.episode import collision_free_start
        from mobipush.world import LidarConfig, Scenario, World

        world = World(Scenario(obstacles=scene_spec.obstacles, limits=scene_spec.limits, seed=seed))
        collision_free_start(world, xy, seed)
        state = world.state
        lidar = LidarConfig()
        angles, ranges = world.scan(lidar)
        started = time.perf_counter()
        costmap, unknown = Costmap.from_scan(grid, state.robot[0:3], angles, ranges, lidar.max_range)
        hit = np.isfinite(ranges)
        beam = state.robot[2] + angles[hit]
        scan_points = np.stack([state.robot[0] + ranges[hit] * np.cos(beam),
                                state.robot[1] + ranges[hit] * np.sin(beam)], axis=1)
    else:
        costmap = Costmap.from_rectangles(grid, scene_spec.obstacles)
    voronoi = voronoi_graph(costmap)
    path = plan_route(costmap, (0.0, 0.0), xy, voronoi, heading)
    shape = CorridorWeights()  # the controller's corridor: its guide's clearance and circle sizes
    corridor = build_corridor(costmap, path, max_radius=shape.max_radius or None, guide_clearance=shape.guide_clearance)
    seconds = time.perf_counter() - started
    plot_planning(plot, costmap, voronoi, corridor, (0.0, 0.0), xy, scan_points, unknown,
                  title=f"{scene_spec.name}: corridor to ({xy[0]:g}, {xy[1]:g})" + (" from the LiDAR scan" if from_scan
                                                                                    else ""))
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    report({"scene": scene_spec.name, "goal": list(xy), "from_scan": from_scan, "cells": list(grid.shape),
            "path_length_m": round(length, 3), "min_corridor_radius_m": round(float(corridor.radii.min()), 3),
            "planning_ms": round(1e3 * seconds, 1), "plot": str(plot)}, as_json)


@command("world-info", "run")
def world_info(
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help=OBJECT_HELP)] = "box",
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP)] = "husky",
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Print the simulated object's and robot's parameters and the world's time steps (checks the specs)."""
    from mobipush.spec.robots import parse_robot_spec
    from mobipush.world import Scenario, World

    robot_spec = parse_robot_spec(robot)
    world = World(Scenario(obj=obj, robot=robot_spec))
    spec = world.spec
    described = robot_spec.describe()
    bumper = described["bumper"]
    shape = (f"round, radius {bumper['radius']:g} m, usable +-{bumper['arc_deg']:g} deg" if bumper["kind"] == "round"
             else f"flat plate {bumper['width']:g} m wide")
    report({"object": spec.name, "kind": spec.kind, "mass": spec.mass, "friction": spec.friction,
            "face_length": spec.face_length, "sim_dt": world.sim_dt, "control_dt": world.control_dt,
            "robot": described["robot"], "footprint": f"{described['length']:g} x {described['width']:g} m",
            "robot_mass": described["mass"], "bumper": shape, "bumper_reach": bumper["reach"],
            "bumper_width": bumper["width"],
            **{f"limits_{name}": (f"v <= {lim['v_max']:g} m/s, |omega| <= {lim['omega_max']:g} rad/s, "
                                  f"a <= {lim['accel_max']:g} m/s^2")
               for name, lim in described["limits"].items()}}, as_json)
