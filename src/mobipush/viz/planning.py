"""Figure 4.2: the planning pipeline in five panels (scan, costmap, Voronoi grid, corridor, normalized corridor)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.patches import Circle

from mobipush.planning.corridor import Corridor
from mobipush.planning.costmap import Costmap
from mobipush.planning.voronoi import VoronoiGraph
from mobipush.viz.style import new_figure, save_figure, styled


def _frame(ax, costmap: Costmap, title: str, start, goal) -> None:
    ax.set_title(title, fontsize=10)
    ax.plot(*start, "o", color="tab:orange", ms=6, label="object start")
    ax.plot(*goal, "X", color="tab:red", ms=8, label="goal")
    x0, x1, y0, y1 = costmap.grid.extent
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")


@styled
def plot_planning(path: str | Path, costmap: Costmap, voronoi: VoronoiGraph, corridor: Corridor, start, goal,
                  scan_points: np.ndarray | None = None, unknown: np.ndarray | None = None,
                  title: str = "") -> Path:
    """Write the five panels of Figure 4.2 to ``path`` (PNG)."""
    extent = costmap.grid.extent
    fig, axes = new_figure(1, 5, figsize=(22, 3.9), constrained_layout=True)
    ax = axes[0]
    if unknown is not None:
        ax.imshow(np.where(unknown, 0.8, 1.0), origin="lower", extent=extent, cmap="gray", vmin=0, vmax=1)
    if scan_points is not None and len(scan_points):
        ax.plot(scan_points[:, 0], scan_points[:, 1], ".", ms=2, color="tab:blue", label="scan returns")
    else:
        ax.imshow(np.where(costmap.occupied, 0.0, 1.0), origin="lower", extent=extent, cmap="gray", vmin=0, vmax=1)
    _frame(ax, costmap, "1. obstacles (scan)" if scan_points is not None else "1. obstacles (scene)", start, goal)
    ax.legend(loc="upper left", fontsize=7)
    ax.set_ylabel("y [m]")
    image = axes[1].imshow(costmap.costs, origin="lower", extent=extent, cmap="magma_r", vmin=0, vmax=254)
    fig.colorbar(image, ax=axes[1], shrink=0.7, label="costmap_2d cost (254 lethal, 253 inscribed)")
    _frame(axes[1], costmap, "2. inflated costmap", start, goal)
    axes[2].imshow(np.where(costmap.occupied, 0.0, 1.0), origin="lower", extent=extent, cmap="gray", vmin=0, vmax=1)
    vy, vx = np.nonzero(voronoi.mask)
    centres = costmap.grid.to_world(np.stack([vy, vx], axis=1))
    axes[2].plot(centres[:, 0], centres[:, 1], ".", ms=1.5, color="tab:green", label="Voronoi grid")
    axes[2].plot(corridor.path[:, 0], corridor.path[:, 1], "-", color="tab:blue", lw=1.5, label="A* path")
    axes[2].legend(loc="upper left", fontsize=7)
    _frame(axes[2], costmap, "3. generalized Voronoi grid and A* path", start, goal)
    axes[3].imshow(np.where(costmap.occupied, 0.0, np.where(corridor.normalized <= 1.0, 0.75, 1.0)),
                   origin="lower", extent=extent, cmap="gray", vmin=0, vmax=1)
    for (cx, cy), r in zip(corridor.path[::6], corridor.radii[::6]):
        axes[3].add_patch(Circle((cx, cy), r, fill=False, lw=0.5, color="tab:blue", alpha=0.6))
    axes[3].plot(corridor.path[:, 0], corridor.path[:, 1], "-", color="tab:blue", lw=1, label="A* path")
    axes[3].plot(corridor.guide[:, 0], corridor.guide[:, 1], "--", color="tab:purple", lw=1.5,
                 label="guide (targets, theta_path)")
    axes[3].legend(loc="upper left", fontsize=7)
    _frame(axes[3], costmap, "4. pushing corridor (circles, grey: inside)", start, goal)
    image = axes[4].imshow(np.minimum(corridor.normalized, 2.0), origin="lower", extent=extent, cmap="viridis",
                           vmin=0, vmax=2)
    axes[4].contour(*costmap.grid.centres(), corridor.normalized, levels=[1.0], colors="white", linewidths=1)
    fig.colorbar(image, ax=axes[4], shrink=0.7, label="M (0 on the path, 1 at the edge; clipped at 2)")
    _frame(axes[4], costmap, "5. normalized corridor M", start, goal)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)
