"""Figures of pushing episodes (Figure 5.3 style)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes

from mobipush.core.episode import EpisodeResult, goal_label
from mobipush.planning import Corridor, Costmap, scene_costmap
from mobipush.spec.objects import ObjectSpec, parse_object_spec
from mobipush.spec.robot import RobotGeometry
from mobipush.spec.robots import parse_robot_spec
from mobipush.spec.scenes import load_scene
from mobipush.viz.style import COLOURS, controller_colour, new_figure, save_figure, styled
from mobipush.viz.world import plot_trajectory, trajectory_key

CORRIDOR_COLOUR = "tab:gray"
GUIDE_COLOUR = "tab:purple"


def draw_planning_background(ax: Axes, costmap: Costmap | None = None, corridor: Corridor | None = None) -> None:
    """The inflated costmap (light grey, darker towards lethal) and the corridor (its edge dashed, the Voronoi
    path dotted, the guide dash-dotted) under a trajectory; :func:`planning_key` explains them."""
    if costmap is not None:
        shade = np.where(costmap.costs > 0, 0.06 + 0.22 * costmap.costs / 254.0, 0.0)
        ax.imshow(np.ma.masked_equal(shade, 0.0), origin="lower", extent=costmap.grid.extent, cmap="Greys",
                  vmin=0, vmax=1, interpolation="nearest", zorder=0)
    if corridor is not None:
        ax.contour(*corridor.grid.centres(), corridor.normalized, levels=[1.0], colors=CORRIDOR_COLOUR,
                   linewidths=0.8, linestyles="dashed", zorder=1)
        ax.plot(corridor.path[:, 0], corridor.path[:, 1], ":", color=CORRIDOR_COLOUR, lw=1.2, zorder=1)
        ax.plot(corridor.guide[:, 0], corridor.guide[:, 1], "-.", color=GUIDE_COLOUR, lw=0.9, alpha=0.7, zorder=1)


def planning_key(costmap: bool, corridor: bool) -> list:
    """Legend entries for what :func:`draw_planning_background` drew."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = []
    if costmap:
        handles.append(Patch(color="0.8", label="inflated costmap (darker = costlier)"))
    if corridor:
        handles += [Line2D([], [], color=CORRIDOR_COLOUR, lw=0.8, ls="--", label="corridor edge"),
                    Line2D([], [], color=CORRIDOR_COLOUR, lw=1.2, ls=":", label="planned path (Voronoi, A*)"),
                    Line2D([], [], color=GUIDE_COLOUR, lw=0.9, ls="-.", alpha=0.7, label="guide")]
    return handles


@styled
def plot_episodes(results: Sequence[EpisodeResult], spec: ObjectSpec, path: str | Path, title: str | None = None,
                  every: int = 15, obstacles: Sequence = (), corridor: Corridor | None = None,
                  costmap: Costmap | None = None, corridors: Sequence[Corridor] = (),
                  robot: RobotGeometry | None = None) -> Path:
    """All episodes on one set of axes: outlines over time, centre paths and goals; with obstacles, the
    costmap and the corridor (or one corridor per episode, ``corridors``) under them; ``robot``: whose outline and
    bumper are drawn (default the Husky)."""
    fig, ax = new_figure(figsize=(9, 6))
    draw_planning_background(ax, costmap, corridor)
    for extra in corridors:
        draw_planning_background(ax, None, extra)
    for i, r in enumerate(results):
        label = f"goal {goal_label(r.goal)}: {r.stop_reason}, {r.accuracy:.2f} m, {r.time:.1f} s"
        plot_trajectory(ax, r.robot, r.object, spec, goal=r.goal, every=every, color=COLOURS[i % len(COLOURS)],
                        label=label, obstacles=obstacles if i == 0 else (), robot=robot)
    episodes = ax.legend(title="object path per episode", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.add_artist(episodes)
    key = trajectory_key(obstacles=bool(obstacles)) + planning_key(costmap is not None,
                                                                   corridor is not None or bool(corridors))
    ax.legend(handles=key, title="marks", loc="lower left", bbox_to_anchor=(1.01, 0.0))
    if title:
        ax.set_title(title)
    return save_figure(fig, path)


Background = Callable[[Axes, dict], Sequence]
"""Draws what lies under a suite record's trajectory (costmap, corridor) and returns the obstacles to draw."""


@styled
def plot_suite_trajectories(records: Sequence[dict], path: str | Path, every: int = 20,
                            background: Background | None = None) -> Path:
    """Figure 5.3 (or, with a scene's ``background``, Figure 5.4) for a suite: one episode per goal (rows) and
    controller (columns), for each object.

    ``records`` are episode records with a ``trajectory`` (the runner keeps it for the first seed).
    """
    with_traj = [r for r in records if "trajectory" in r]
    keys = list(dict.fromkeys((r["object"], tuple(r["goal"])) for r in with_traj))
    controllers = sorted({r["controller"] for r in with_traj}, key=_controller_order)
    if not keys:
        raise ValueError("no episode records with trajectories to plot")
    fig, axes = new_figure(len(keys), len(controllers), figsize=(4.2 * len(controllers), 2.6 * len(keys)),
                             squeeze=False)
    by_key = {(r["object"], tuple(r["goal"]), r["controller"]): r for r in with_traj}
    for i, (obj, goal) in enumerate(keys):
        for j, ctrl in enumerate(controllers):
            ax = axes[i, j]
            r = by_key.get((obj, goal, ctrl))
            if r is not None:
                traj = r["trajectory"]
                obstacles = background(ax, r) if background is not None else ()
                plot_trajectory(ax, np.array(traj["robot"]), np.array(traj["object"]), parse_object_spec(obj),
                                goal=goal, every=every, color=controller_colour(ctrl, j), obstacles=obstacles,
                                robot=parse_robot_spec(r.get("robot", "husky")).geometry)
                ax.set_title(f"{ctrl}, {obj}, goal {goal_label(goal)}\n"
                             f"{r['stop_reason']}, {r['accuracy']:.2f} m, {r['time']:.1f} s", fontsize=8)
            # equal scales; on the data limits (no blank bands between rows) unless a scene fixed the limits
            ax.set_aspect("equal", adjustable="box" if background is not None else "datalim")
            ax.tick_params(labelsize=7)
    fig.tight_layout()
    scene = background is not None
    fig.legend(handles=trajectory_key(obstacles=scene) + planning_key(scene, scene), loc="upper center", ncol=3,
               bbox_to_anchor=(0.5, 0.0), title="object path in the controller's colour; marks")
    return save_figure(fig, path)


@styled
def plot_pushes(records: Sequence[dict], path: str | Path, background: Background | None = None,
                title: str | None = None, columns: int = 3, every: int = 20) -> Path:
    """Every episode of ``records`` (each with its ``trajectory``) in a panel of its own, titled with its seed, goal,
    stop reason, accuracy and time: a tuning run at a glance (``mobipush tune-controller --figure``).
    ``background``: a scene's costmap and first corridor (:func:`scene_background`)."""

    if not records or any("trajectory" not in r for r in records):
        raise ValueError("plot_pushes needs episode records, each with its trajectory")
    columns = min(columns, len(records))
    rows = math.ceil(len(records) / columns)
    fig, axes = new_figure(rows, columns, figsize=(4.2 * columns, 2.6 * rows), squeeze=False)
    for ax in axes.flat[len(records):]:
        ax.set_axis_off()
    for ax, r in zip(axes.flat, records):
        obstacles = background(ax, r) if background is not None else ()
        traj = r["trajectory"]
        plot_trajectory(ax, np.array(traj["robot"]), np.array(traj["object"]), parse_object_spec(r["object"]),
                        goal=r["goal"], robot=parse_robot_spec(r.get("robot", "husky")).geometry, every=every,
                        color=controller_colour(r["controller"]), obstacles=obstacles)
        ax.set_title(f"seed {r['seed']}, goal {goal_label(r['goal'])}\n"
                     f"{r['stop_reason']}, {r['accuracy']:.2f} m, {r['time']:.1f} s", fontsize=8)
        ax.set_aspect("equal", adjustable="box" if background is not None else "datalim")
        ax.tick_params(labelsize=7)
    top = 1.0
    if title:  # a band of 0.4 inch above the panels, whatever the figure's height
        top = 1.0 - 0.4 / fig.get_figheight()
        fig.suptitle(title, fontsize=9, y=1.0 - 0.1 / fig.get_figheight(), va="top")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, top))
    return save_figure(fig, path)


@styled
def plot_robot_trajectories(records_by_robot: dict[str, Sequence[dict]], path: str | Path, every: int = 25) -> Path:
    """Each robot's pushes side by side: one panel per robot (rows) and controller (columns), the first seed's
    episode to every goal in it, the robot drawn with its own footprint and bumper.

    ``records_by_robot``: robot spec -> episode records (those with a ``trajectory`` are drawn).
    """

    robots = [robot for robot, records in records_by_robot.items() if any("trajectory" in r for r in records)]
    if not robots:
        raise ValueError("no episode records with trajectories to plot")
    controllers = sorted({r["controller"] for robot in robots for r in records_by_robot[robot] if "trajectory" in r},
                         key=_controller_order)
    fig, axes = new_figure(len(robots), len(controllers), figsize=(5.0 * len(controllers), 3.4 * len(robots)),
                             squeeze=False)
    for i, robot in enumerate(robots):
        geometry = parse_robot_spec(robot).geometry
        for j, ctrl in enumerate(controllers):
            ax = axes[i, j]
            mine = [r for r in records_by_robot[robot] if "trajectory" in r and r["controller"] == ctrl]
            for k, r in enumerate(mine):
                traj = r["trajectory"]
                plot_trajectory(ax, np.array(traj["robot"]), np.array(traj["object"]), parse_object_spec(r["object"]),
                                goal=r["goal"], robot=geometry, every=every, color=COLOURS[k % len(COLOURS)])
            done = sum(r["success"] for r in mine)
            ax.set_title(f"{robot}, {ctrl}: {done} / {len(mine)} pushes of seed "
                         f"{mine[0]['seed'] if mine else '-'} succeeded", fontsize=8)
            ax.set_aspect("equal", adjustable="datalim")
            ax.tick_params(labelsize=7)
    fig.tight_layout()
    fig.legend(handles=trajectory_key(), loc="upper center", ncol=3, bbox_to_anchor=(0.5, 0.0),
               title="one colour per goal; marks")
    return save_figure(fig, path)


@styled
def plot_suite_distributions(records: Sequence[dict], path: str | Path) -> Path:
    """Accuracy (successful episodes) and pushing time distributions per goal and controller, per object."""
    objects = sorted({r["object"] for r in records})
    goals = list(dict.fromkeys(tuple(r["goal"]) for r in records))
    controllers = sorted({r["controller"] for r in records}, key=_controller_order)
    fig, axes = new_figure(len(objects), 2, figsize=(13, 3.6 * len(objects)), squeeze=False)
    width = 0.8 / max(len(controllers), 1)
    for i, obj in enumerate(objects):
        for j, metric in enumerate(("accuracy", "time")):
            ax = axes[i, j]
            for k, ctrl in enumerate(controllers):
                data = [[r[metric] for r in records if r["object"] == obj and tuple(r["goal"]) == g
                         and r["controller"] == ctrl and r["success"]] for g in goals]
                positions = [g + (k - (len(controllers) - 1) / 2) * width for g in range(len(goals))]
                kept = [(p, d) for p, d in zip(positions, data) if d]
                if not kept:
                    continue
                parts = ax.boxplot([d for _, d in kept], positions=[p for p, _ in kept], widths=width * 0.9,
                                   patch_artist=True, showfliers=True, flierprops={"markersize": 3},
                                   medianprops={"color": "black"})
                for box in parts["boxes"]:
                    box.set_facecolor(controller_colour(ctrl, k))
                    box.set_alpha(0.6)
                ax.plot([], [], color=controller_colour(ctrl, k), lw=6, alpha=0.6, label=ctrl)
            ax.set_xticks(range(len(goals)), [f"({g[0]:g}, {g[1]:g})" for g in goals], fontsize=8)
            ax.set_xlabel("goal [m]")
            ax.set_ylabel("accuracy [m]" if metric == "accuracy" else "pushing time [s]")
            name = "accuracy" if metric == "accuracy" else "pushing time"
            ax.set_title(f"{obj}: {name} per goal (successful episodes; box: quartiles, line: median)", fontsize=9)
            ax.grid(alpha=0.3, axis="y")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def _controller_order(name: str) -> tuple[int, str]:
    return ({"mppi": 0, "adaptive": 1, "sac": 2}.get(name, 9), name)


def scene_background(scene: str, start=(0.0, 0.0)) -> Background:
    """A :data:`Background` for the records of a scene's suite: its costmap, and the corridor as the controller
    first planned it (the suite's planner settings, from the record's first object pose, or from ``start``
    with no heading for a record without a trajectory) to the record's goal."""
    from mobipush.control.corridor_planner import CorridorPlanner

    spec = load_scene(scene)
    costmap = scene_costmap(spec)
    planner = CorridorPlanner(costmap)

    def draw(ax: Axes, record: dict) -> Sequence:
        first = record["trajectory"]["object"][0] if "trajectory" in record else None
        planner.clear()
        corridor, _ = planner.corridor_for(first[0:2] if first is not None else start, record["goal"],
                                           first[2] if first is not None else None)
        draw_planning_background(ax, costmap, corridor)
        x0, x1, y0, y1 = costmap.grid.extent
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        return spec.obstacles

    return draw


@styled
def plot_degradation(rows: Sequence, sweep, path: str | Path) -> Path:
    """Degradation curves of a fault sweep (:mod:`mobipush.experiments.fault_sweeps`): per fault family, success and
    mean accuracy (successful episodes) against severity, one line per controller, the clean run at severity 0.
    ``sweep``: its ``families`` and ``severities``."""
    severities = sweep.severities
    families = [f.name for f in sweep.families]
    controllers = sorted({r.controller for r in rows}, key=_controller_order)
    columns = 4
    blocks = -(-len(families) // columns)
    fig, axes = new_figure(2 * blocks, columns, figsize=(3.3 * columns, 2.5 * 2 * blocks), squeeze=False)
    markers = ("o-", "s--", "^:", "d-.")
    levels = ["clean", *severities]
    for n, family in enumerate(families):
        block, column = divmod(n, columns)
        top, bottom = axes[2 * block, column], axes[2 * block + 1, column]
        values = {r.severity: r.value for r in rows if r.family == family}
        for k, controller in enumerate(controllers):
            by_level = {"clean": next((r for r in rows if r.family == "clean" and r.controller == controller), None)}
            by_level.update({r.severity: r for r in rows if r.family == family and r.controller == controller})
            xs = [i for i, level in enumerate(levels) if by_level.get(level) is not None]
            colour = controller_colour(controller, k)
            style = markers[k % len(markers)]
            top.plot(xs, [by_level[levels[i]].success for i in xs], style, color=colour, label=controller, ms=4)
            bottom.plot(xs, [by_level[levels[i]].accuracy for i in xs], style, color=colour, label=controller, ms=4)
        top.set_title(family, fontsize=10)
        top.set_ylim(-0.05, 1.05)
        top.set_ylabel("success")
        bottom.set_ylabel("accuracy [m]")
        bottom.set_ylim(bottom=0)
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
        top.set_xticks(range(len(levels)), [])
        ticks = [f"{s}\n{values.get(s, '')}".replace(", ", "\n") for s in severities]
        bottom.set_xticks(range(len(levels)), ["clean", *ticks], fontsize=7)
    for n in range(len(families), blocks * columns):
        block, column = divmod(n, columns)
        axes[2 * block, column].axis("off")
        axes[2 * block + 1, column].axis("off")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(controllers), frameon=False,
               bbox_to_anchor=(0.5, 1.02))
    fig.suptitle(f"Fault sweep '{sweep.name}': success (all episodes) and mean accuracy (successful ones)",
                 y=1.05, fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)


def short_object_name(spec: str) -> str:
    """A short label of an object spec: ``box:mass=8,friction=0.5`` -> ``box m8 f0.5`` (presets unchanged)."""
    if ":" not in spec:
        return spec
    kind, params = spec.split(":", 1)
    return " ".join([kind, *(f"{key[:1]}{value}" for key, value in (p.split("=", 1) for p in params.split(",")))])


@styled
def plot_ablations(rows: Sequence, defaults: dict, path: str | Path) -> Path:
    """Each ablation's paired differences against the default (:class:`~mobipush.experiments.ablations.VariantRow`):
    success and accuracy, the mean with its 95% bootstrap CI; zero is the default. ``defaults``: the default's
    figures per object (rows are labelled with their object when there are several)."""
    fig, axes = new_figure(1, 2, figsize=(12, 0.55 * len(rows) + 1.8), sharey=True)
    several = len(defaults) > 1
    names = [f"{r.variant} ({short_object_name(r.object)})" if several else r.variant for r in rows]
    y = np.arange(len(rows))[::-1]
    for ax, (label, value, ci, unit) in zip(axes, (
            ("success", "success_difference", "success_ci", "rate"),
            ("accuracy", "accuracy_difference", "accuracy_ci", "m"))):
        means = np.array([getattr(r, value) for r in rows], dtype=float)
        lows = np.array([getattr(r, ci)[0] for r in rows], dtype=float)
        highs = np.array([getattr(r, ci)[1] for r in rows], dtype=float)
        ax.errorbar(means, y, xerr=[np.nan_to_num(means - lows), np.nan_to_num(highs - means)], fmt="o",
                    color=COLOURS[0], capsize=4)
        ax.axvline(0.0, color="black", lw=0.8)
        if several:
            bases = "\n".join(f"{short_object_name(obj)}: {d[label]:.3f}" for obj, d in defaults.items())
            ax.set_xlabel(f"{label}: variant - default [{unit}]; the default's:\n{bases}", fontsize=8)
        else:
            ax.set_xlabel(f"{label}: variant - default [{unit}] (default {defaults[next(iter(defaults))][label]:.3f})")
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(y, names)
    axes[0].set_title("success over all pairs (higher is better)", fontsize=9)
    axes[1].set_title("accuracy over pairs where both succeeded (lower is better)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)
