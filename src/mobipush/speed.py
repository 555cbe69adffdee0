"""How fast the parts run, in one process and one record: ``mobipush bench speed``.

Four parts, on the command's torch thread count (``mobipush --threads N bench speed``; one by default, as a suite's
worker or the robot's controller runs):

* ``world``: simulated seconds per wall second of one MuJoCo world, pushing (a box and a cylinder);
* ``planning``: section 4.1.3's pipeline, costmap to corridor fields, on the shipped scenes (medians);
* ``step``: the pushing controller's ``act`` with the shipped model on a real push, back to back and paced at the
  10 Hz control rate (the core idles between steps, as on the robot);
* ``ros``: the push controller node's state-to-command latency over a push on the simulated lab (ROS 2 by
  default; every node its own process), beside the in-process step: the middleware's share.

The record carries the commit, the CPU (model, instruction sets, family) and the settings that made it.
``bench-mppi`` breaks the controller's step into phases; this is the whole picture at a glance.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from mobipush.errors import InputError

PARTS = ("world", "planning", "step", "ros")
SPEED_GOAL = (40.0, 0.0)
"""A goal far enough that no timed push arrives."""
SPEED_SEED = 10000


def median_ms(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    """The median wall time [ms] of ``repeats`` calls of ``fn`` and its last result."""
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(1e3 * (time.perf_counter() - start))
    return float(np.median(times)), out


def world_speed(seconds: float = 60.0, obj: str = "box") -> dict:
    """One world pushing ``obj`` for ``seconds`` of simulated time (restarted every 15 s so the robot keeps
    pushing): the real-time factor and control steps per second."""
    from mobipush.world import Scenario, World

    world = World(Scenario(obj=obj, seed=0))
    world.reset(goal=(3.0, 0.0), contact_offset=0.05)
    steps = round(seconds / world.control_dt)
    start = time.perf_counter()
    for k in range(steps):
        world.step((0.4, 0.3 * math.sin(0.05 * k)))
        if k % 150 == 149:
            world.reset(goal=(3.0, 0.0), contact_offset=0.05)
    wall = time.perf_counter() - start
    return {"object": obj, "sim_seconds": seconds, "wall_seconds": round(wall, 3),
            "real_time_factor": round(seconds / wall, 1), "physics_dt": world.sim_dt,
            "control_steps_per_second": round(steps / wall, 1)}


def planning_speed(bounds, obstacles, start, goal, repeats: int = 20) -> dict:
    """Medians [ms] of each stage of the planning pipeline on one map: the inflated costmap, the Voronoi graph, the
    way (A* along an object heading of 0.4 rad), the corridor, and the corridor cost's fields."""
    from mobipush.control.corridor_cost import CorridorWeights, corridor_fields
    from mobipush.planning import Costmap, build_corridor, plan_route, scene_grid, voronoi_graph

    grid = scene_grid(bounds, margin=0.0)
    costmap_ms, costmap = median_ms(lambda: Costmap.from_rectangles(grid, obstacles), repeats)
    voronoi_ms, voronoi = median_ms(lambda: voronoi_graph(costmap), repeats)
    path_ms, path = median_ms(lambda: plan_route(costmap, start, goal, voronoi, heading=0.4), repeats)
    shape = CorridorWeights()
    corridor_ms, corridor = median_ms(lambda: build_corridor(costmap, path, guide_clearance=shape.guide_clearance),
                                      repeats)
    fields_ms, _ = median_ms(lambda: corridor_fields(costmap, corridor, np.asarray(goal), shape), repeats)
    return {"cells": list(grid.shape), "costmap_ms": round(costmap_ms, 1), "voronoi_ms": round(voronoi_ms, 1),
            "path_ms": round(path_ms, 1), "corridor_ms": round(corridor_ms, 1), "fields_ms": round(fields_ms, 1),
            "costmap_to_corridor_ms": round(costmap_ms + voronoi_ms + path_ms + corridor_ms, 1),
            "replan_ms": round(path_ms + corridor_ms + fields_ms, 1)}


def random_rectangles(seed: int, count: int = 8) -> tuple:
    """``count`` rectangles on a 10 x 6 m map from ``seed``, clear of the start (0, 0) and the goal (9.5, 0)."""
    from mobipush.spec.scenes import Obstacle

    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        centre = rng.uniform((1.0, -2.5), (9.0, 2.5))
        if np.hypot(*centre) < 1.2 or np.hypot(*(centre - (9.5, 0.0))) < 1.0:
            continue
        out.append(Obstacle(tuple(centre), tuple(rng.uniform(0.3, 0.9, 2)), float(rng.uniform(0, np.pi))))
    return tuple(out)


def planning_maps(repeats: int = 20, seed: int = 0) -> dict:
    """:func:`planning_speed` on a random 10 x 6 m map with eight rectangles and on every shipped scene."""
    from mobipush.spec.scenes import SHIPPED_SCENES, load_scene

    maps = {"10x6 m, 8 random rectangles": planning_speed((-0.5, 9.5, -3.0, 3.0), random_rectangles(seed),
                                                         (0.0, 0.0), (9.0, 0.0), repeats)}
    for name in SHIPPED_SCENES:
        scene = load_scene(name)
        maps[name] = planning_speed(scene.bounds, scene.obstacles, (0.0, 0.0), scene.goals[0], repeats)
    return maps


def step_speed(samples: int = 256, steps: int = 60, period: float = 0.0, threads: int = 1) -> dict:
    """The pushing controller's ``act`` [ms] in this process on ``threads`` torch threads, along a push from seed
    10000's start: back to back, or one step every ``period`` seconds (the control rate: colder caches between
    steps). The first five steps (warm-up) are left out."""
    import torch

    from mobipush.core.state import sample_initial_condition
    from mobipush.registry import make_controller
    from mobipush.world import World

    torch.set_num_threads(threads)
    world = World()
    init = sample_initial_condition(SPEED_SEED, world.spec.face_length)
    state = world.reset(goal=SPEED_GOAL, robot_angle=init.robot_angle, object_angle=init.object_angle,
                        contact_offset=init.contact_offset)
    controller = make_controller("mppi", samples=samples)
    controller.reset(SPEED_SEED)
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        command = controller.act(state, SPEED_GOAL)
        times.append(time.perf_counter() - start)
        state = world.step(command)
        if period > 0:
            time.sleep(max(0.0, start + period - time.perf_counter()))
    t = np.array(times[5:]) * 1e3
    return {"median_ms": float(np.median(t)), "p95_ms": float(np.percentile(t, 95)),
            "p99_ms": float(np.percentile(t, 99))}


def ros_latency(samples: int = 256, duration: float = 60.0, ros: int = 2, pin: bool = False, threads: int = 1) -> dict:
    """The push controller node's latency over a ``duration`` s push on the simulated lab (every node its own
    process; the controller on ``threads`` torch threads): in-node and mocap-to-``cmd_vel`` percentiles [ms], missed
    10 Hz deadlines, the step in the node."""
    from mobipush.ros.sim_push import run_ros_sim

    out = Path(tempfile.mkdtemp(prefix="mobipush-latency-"))
    run = run_ros_sim(SPEED_GOAL, out, seed=SPEED_SEED, samples=samples, timeout=duration, pin_cpus=pin, ros=ros,
                      threads=threads)
    summary = run.latency_summary()
    summary["act_p95_ms"] = float(np.percentile(run.act_times, 95) * 1e3)
    if "missed_deadlines" not in summary:  # without the bridge's frame log: in-node latencies and skipped states
        summary["missed_deadlines"] = summary["over_100ms"] + summary["skipped_states"]
    if run.mocap_to_cmd.size:
        lat = run.mocap_to_cmd * 1e3
        summary["mocap_to_cmd_percentiles_ms"] = {str(q): float(np.percentile(lat, q)) for q in (5, 25, 50, 75, 95, 99)}
    summary["pushed_s"] = run.result.time
    return summary


def ros_available(ros: int) -> str | None:
    """Why ROS ``ros`` cannot run here (the fix), or None when it can."""
    if ros == 2:
        from mobipush.ros.stack2 import ros2_available

        return ros2_available()
    from mobipush.ros.stack import ros_available as ros1_available

    return ros1_available()


def bench_speed(parts: Sequence[str] = PARTS, samples: int = 256, world_seconds: float = 60.0,
                planning_repeats: int = 20, ros_duration: float = 60.0, ros: int = 2, threads: int = 1,
                progress: Callable[[str], None] | None = None) -> dict:
    """The record of ``mobipush bench speed``: each of ``parts`` timed on ``threads`` torch threads (the
    controller's step in process and in the ROS node), with the provenance and the settings.

    Raises:
        InputError: an unknown part or a setting out of range.
    """
    from mobipush.core.cpu import cpu_info
    from mobipush.core.source import commit_record

    unknown = sorted(set(parts) - set(PARTS))
    if unknown or not parts:
        raise InputError(f"bench speed: parts {unknown or list(parts)}: choose from {', '.join(PARTS)}")
    if samples < 1 or world_seconds <= 0 or planning_repeats < 1 or ros_duration <= 0 or ros not in (1, 2):
        raise InputError("bench speed: --samples, --world-seconds, --repeats and --ros-seconds must be positive, "
                         "--ros 1 or 2")
    if not isinstance(threads, int) or threads < 1:
        raise InputError(f"bench speed: threads={threads!r} must be an integer >= 1")
    import torch

    torch.set_num_threads(threads)
    cpu = cpu_info()
    record = {**commit_record(), "cpu": {**asdict(cpu), "family": cpu.family}, "torch_threads": threads,
              "settings": {"parts": list(parts), "samples": samples, "world_seconds": world_seconds,
                           "planning_repeats": planning_repeats, "ros_seconds": ros_duration, "ros": ros}}
    say = progress or (lambda _: None)
    if "world" in parts:
        say("world")
        record["world"] = [world_speed(world_seconds, obj) for obj in ("box", "cylinder")]
    if "planning" in parts:
        say("planning")
        record["planning"] = planning_maps(planning_repeats)
    if "step" in parts or "ros" in parts:
        say("step")
        record["step"] = {"back_to_back": step_speed(samples, threads=threads),
                          "at_10hz": step_speed(samples, period=0.1, threads=threads)}
    if "ros" in parts:
        why = ros_available(ros)
        if why is not None:
            record["ros"] = {"skipped": f"ROS {ros} is not usable here: {why}"}
        else:
            say(f"ros {ros}")
            over = ros_latency(samples, ros_duration, ros, threads=threads)
            if "mocap_to_cmd_median_ms" in over:
                over["share_vs_in_process_10hz_ms"] = (over["mocap_to_cmd_median_ms"]
                                                       - record["step"]["at_10hz"]["median_ms"])
            record["ros"] = over
    return record
