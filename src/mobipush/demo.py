"""``mobipush demo``: the learning-based MPPI pushes the thesis box to the six goals of Figure 4.6 (or, with
``--scene``, to a scene's goals between its obstacles, drawn over the costmap and the corridors).

``run_scripted_demo`` is the model-free smoke version (a straight push, rendered).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from matplotlib.image import imsave

from mobipush.core.episode import THESIS_GOALS, EpisodeProtocol, goal_label, pose_goal
from mobipush.core.io import atomic_write_bytes
from mobipush.errors import InputError
from mobipush.experiments import run_episode
from mobipush.experiments.episode import FirstCorridor, all_observers
from mobipush.experiments.provenance import current_provenance
from mobipush.experiments.video import Clip, PlanLog, save_video
from mobipush.planning import scene_costmap
from mobipush.registry import ControllerRequest, default_registry
from mobipush.spec.scenes import load_scene
from mobipush.viz.experiments import plot_episodes
from mobipush.viz.style import new_figure, save_figure, styled
from mobipush.viz.world import plot_trajectory, trajectory_key
from mobipush.world import Scenario, World
from mobipush.world.render import TopDownRenderer

DEMO_GOAL = (3.0, 0.0)
DEMO_SPEED = 0.3


def scripted_push(world: World, seconds: float, speed: float = DEMO_SPEED) -> tuple[np.ndarray, np.ndarray]:
    """Push straight at ``speed`` for ``seconds``; returns robot ``(T, 5)`` and object ``(T, 6)`` states."""
    state = world.state
    robots, objects = [state.robot], [state.object]
    for _ in range(int(round(seconds / world.control_dt))):
        state = world.step((speed, 0.0))
        robots.append(state.robot)
        objects.append(state.object)
    return np.array(robots), np.array(objects)


def run_scripted_demo(out: Path, seconds: float = 6.0, seed: int = 0) -> dict:
    """Run the scripted push, save ``render.png``, ``trajectory.png`` and ``metrics.json`` in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    world = World(Scenario(obj="box", seed=seed))
    world.reset(goal=DEMO_GOAL)
    start = time.perf_counter()
    robots, objects = scripted_push(world, seconds)
    wall = time.perf_counter() - start
    with TopDownRenderer(world, width=800, height=500) as renderer:
        image = renderer.render()
    imsave(out / "render.png", image)

    _plot_scripted(out / "trajectory.png", robots, objects, world.spec, seconds)

    final = objects[-1]
    metrics = {
        "object_distance_pushed_m": round(float(np.linalg.norm(final[0:2] - objects[0, 0:2])), 4),
        "object_lateral_drift_m": round(float(final[1]), 4),
        "object_rotation_deg": round(float(np.degrees(final[2])), 3),
        "distance_to_goal_m": round(float(np.linalg.norm(final[0:2] - np.array(DEMO_GOAL))), 4),
        "in_contact_at_end": bool(world.state.in_contact),
        "real_time_factor": round(seconds / wall, 1),
        "outputs": str(out),
    }
    atomic_write_bytes(out / "metrics.json", json.dumps(metrics, indent=2).encode())
    return metrics


@styled
def _plot_scripted(path: Path, robots: np.ndarray, objects: np.ndarray, spec, seconds: float) -> None:
    fig, ax = new_figure(figsize=(8, 4))
    plot_trajectory(ax, robots, objects, spec, goal=DEMO_GOAL, label="object path")
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + trajectory_key(), loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"Scripted straight push at {DEMO_SPEED} m/s for {seconds:.0f} s")
    save_figure(fig, path)


def metrics_table(results) -> str:
    """A Markdown table of episode metrics."""
    lines = ["| goal | stop | success | accuracy [m] | time [s] | path O [m] | path R [m] |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {goal_label(r.goal)} | {r.stop_reason} | {int(r.success)} | {r.accuracy:.3f} | "
                     f"{r.time:.1f} | {r.path_length_object:.2f} | {r.path_length_robot:.2f} |")
    return "\n".join(lines) + "\n"


def run_demo(out: Path, seed: int = 0, samples: int | None = None, progress=None, scene: str | None = None,
             videos: tuple[str, ...] = (), device: str = "cpu", robot: str = "husky",
             goals: tuple[tuple[float, ...], ...] | None = None):
    """Push to the six thesis goals (or, with ``scene``, to the scene's goals between its obstacles) from the
    seed's initial condition; write ``demo.png``, ``metrics.json`` (the episodes' metrics with the run's
    settings and provenance) and ``metrics.md`` to ``out``, and a film of the
    pushes as ``demo.mp4`` / ``demo.gif`` for each of ``videos`` (``"mp4"``, ``"gif"``). ``robot``: the robot spec
    pushing (:mod:`mobipush.spec.robots`), with the MPPI on that robot's shipped model; ``goals``: these goals
    instead, ``(x, y)`` or pose goals ``(x, y, yaw [deg])`` (free space). Returns the episode results and the
    Markdown table."""
    out = Path(out)
    spec = load_scene(scene) if scene is not None else None
    if goals is not None and spec is not None and any(len(g) == 3 for g in goals):
        raise InputError("demo goals with a heading are planned in free space only (no scene)")
    goals = goals or (THESIS_GOALS if spec is None else spec.goals)
    if not goals:
        raise InputError(f"scene {spec.name!r} has no goals for the demo")
    costmap = scene_costmap(spec) if spec is not None else None
    out.mkdir(parents=True, exist_ok=True)
    limits = spec.limits if spec is not None else "sim"
    scenario = Scenario(obj="box", limits=limits, obstacles=spec.obstacles if spec is not None else (), robot=robot)
    controller = default_registry().build("mppi", ControllerRequest(samples=samples, seed=seed, scene=scene,
                                                                    limits=limits, device=device, robot=robot))
    protocol = EpisodeProtocol(timeout=spec.timeout) if spec is not None else None
    results, clips, corridors = [], [], []
    for goal in goals:
        plans = PlanLog(controller) if videos else None
        first = FirstCorridor(controller)
        result = run_episode(controller, pose_goal(goal), seed, scenario, protocol, name="mppi",
                             observer=all_observers(plans, first))
        results.append(result)
        if first.corridor is not None:
            corridors.append(first.corridor)
        if videos:
            clips.append(Clip(result, plans.plans, first.corridor.guide if first.corridor is not None else None))
        if progress:
            progress(result)
    if videos:
        save_video(clips, scenario, [out / f"demo.{kind}" for kind in videos])
    where = "six goals" if spec is None and len(goals) == 6 else (
        f"{len(goals)} goals" if spec is None else f"scene {spec.name}")
    who = "" if robot == "husky" else f", robot {robot}"
    plot_episodes(results, scenario.object_spec, out / "demo.png",
                  title=f"Learning-based MPPI, thesis box, {where}{who} (seed {seed})",
                  obstacles=scenario.obstacles, costmap=costmap, corridors=corridors, robot=scenario.robot)
    table = metrics_table(results)
    atomic_write_bytes(out / "metrics.md", table.encode())
    record = {"seed": seed, "samples": samples, "robot": robot, "scene": scene, "provenance": current_provenance(),
              "episodes": [r.metrics() for r in results]}
    atomic_write_bytes(out / "metrics.json", json.dumps(record, indent=2).encode())
    return results, table