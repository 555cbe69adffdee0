"""Figures of pushing episodes (Figure 5.3 style)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mobipush.experiments.episode import EpisodeResult  # noqa: E402
from mobipush.figures import save_figure  # noqa: E402
from mobipush.objects import ObjectSpec, parse_object_spec  # noqa: E402
from mobipush.world.plot import plot_trajectory  # noqa: E402

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")


def plot_episodes(results: Sequence[EpisodeResult], spec: ObjectSpec, path: str | Path, title: str | None = None,
                  every: int = 15, obstacles: Sequence = (), corridor=None) -> Path:
    """All episodes on one set of axes: outlines over time, centre paths and goals; with obstacles (and a
    corridor: its planned path and edge) under them."""
    fig, ax = plt.subplots(figsize=(9, 6))
    if corridor is not None:
        ax.contour(*corridor.grid.centres(), corridor.normalized, levels=[1.0], colors="tab:gray", linewidths=0.8,
                   linestyles="dashed")
        ax.plot(corridor.path[:, 0], corridor.path[:, 1], ":", color="tab:gray", lw=1.2, label="planned path")
    for i, r in enumerate(results):
        label = f"({r.goal[0]:g}, {r.goal[1]:g}): {r.stop_reason}, {r.accuracy:.2f} m, {r.time:.1f} s"
        plot_trajectory(ax, r.robot, r.object, spec, goal=r.goal, every=every, color=_COLOURS[i % len(_COLOURS)],
                        label=label, obstacles=obstacles if i == 0 else ())
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_suite_trajectories(records: Sequence[dict], path: str | Path, every: int = 20) -> Path:
    """Figure 5.3 for a suite: one episode per goal (rows) and controller (columns), for each object.

    ``records`` are episode records with a ``trajectory`` (the runner keeps it for the first seed).
    """
    with_traj = [r for r in records if "trajectory" in r]
    keys = list(dict.fromkeys((r["object"], tuple(r["goal"])) for r in with_traj))
    controllers = sorted({r["controller"] for r in with_traj}, key=_controller_order)
    if not keys:
        raise ValueError("no episode records with trajectories to plot")
    fig, axes = plt.subplots(len(keys), len(controllers), figsize=(4.2 * len(controllers), 3.0 * len(keys)),
                             squeeze=False)
    by_key = {(r["object"], tuple(r["goal"]), r["controller"]): r for r in with_traj}
    for i, (obj, goal) in enumerate(keys):
        for j, ctrl in enumerate(controllers):
            ax = axes[i, j]
            r = by_key.get((obj, goal, ctrl))
            if r is not None:
                traj = r["trajectory"]
                plot_trajectory(ax, np.array(traj["robot"]), np.array(traj["object"]), parse_object_spec(obj),
                                goal=goal, every=every, color=_COLOURS[j % len(_COLOURS)])
                ax.set_title(f"{ctrl}, {obj}, goal ({goal[0]:g}, {goal[1]:g})\n"
                             f"{r['stop_reason']}, {r['accuracy']:.2f} m, {r['time']:.1f} s", fontsize=8)
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_suite_distributions(records: Sequence[dict], path: str | Path) -> Path:
    """Accuracy (successful episodes) and pushing time distributions per goal and controller, per object."""
    objects = sorted({r["object"] for r in records})
    goals = list(dict.fromkeys(tuple(r["goal"]) for r in records))
    controllers = sorted({r["controller"] for r in records}, key=_controller_order)
    fig, axes = plt.subplots(len(objects), 2, figsize=(13, 3.6 * len(objects)), squeeze=False)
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
                                   patch_artist=True, showfliers=True, flierprops={"markersize": 3})
                for box in parts["boxes"]:
                    box.set_facecolor(_COLOURS[k % len(_COLOURS)])
                    box.set_alpha(0.6)
                ax.plot([], [], color=_COLOURS[k % len(_COLOURS)], lw=6, alpha=0.6, label=ctrl)
            ax.set_xticks(range(len(goals)), [f"({g[0]:g}, {g[1]:g})" for g in goals], fontsize=8)
            ax.set_ylabel("accuracy [m]" if metric == "accuracy" else "pushing time [s]")
            ax.set_title(f"{obj}: {metric} per goal (successful episodes)", fontsize=9)
            ax.grid(alpha=0.3, axis="y")
            ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def _controller_order(name: str) -> tuple[int, str]:
    return ({"mppi": 0, "adaptive": 1, "sac": 2}.get(name, 9), name)
