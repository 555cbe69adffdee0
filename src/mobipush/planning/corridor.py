"""The pushing corridor (section 4.1.3): circles fitted along the path, their union, and its normalised form.

Each path point ``c_i`` gets a circle of radius ``r_i``, its clearance (distance to the nearest obstacle's
edge, the map's border included).
The corridor is the union of the circles; the normalised corridor is ``M(p) = min_i |p - c_i| / r_i``: 0 on
the path, 1 at the corridor's edge, larger outside. ``theta_path`` is the direction from the object to an
intermediate target a lookahead further along the path, which the controller's C11 term turns the object to.

The Voronoi path keeps the most clearance but zigzags (it joins the start to the Voronoi grid by the shortest
segment, and follows the grid's kinks); a heading taken from it swings by tens of degrees within a metre. The
targets are therefore taken on the *guide*: the same path pulled taut while it stays within the inner part of
the corridor (``M <= guide_limit``), so it keeps clear of obstacles and turns only where the corridor does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from mobipush.errors import InputError
from mobipush.planning.costmap import Costmap, clearance
from mobipush.planning.grid import GridSpec
from mobipush.planning.voronoi import VoronoiGraph, plan_path


@dataclass(frozen=True)
class Corridor:
    """A pushing corridor on a grid.

    Attributes:
        path: ``(N, 2)`` the path in W [m].
        radii: ``(N,)`` circle radius at each path point [m].
        grid: the grid of ``normalized``.
        normalized: ``(rows, cols)`` float32: ``M`` at the cell centres.
        guide: ``(G, 2)`` the path pulled taut inside the corridor (module docstring), one point per cell
            length; :meth:`target` and :meth:`theta_path` follow it. Default: ``path``.
    """

    path: np.ndarray
    radii: np.ndarray
    grid: GridSpec
    normalized: np.ndarray
    guide: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.guide is None:
            object.__setattr__(self, "guide", self.path)

    def normalized_at(self, xy) -> np.ndarray:
        """``M`` at points ``xy (..., 2)``, bilinear between cell centres (clamped at the map's edge)."""
        xy = np.asarray(xy, dtype=float)
        r = self.grid.resolution
        col = (xy[..., 0] - self.grid.origin[0]) / r - 0.5
        row = (xy[..., 1] - self.grid.origin[1]) / r - 0.5
        flat = ndimage.map_coordinates(self.normalized, [row.reshape(-1), col.reshape(-1)], order=1, mode="nearest")
        return flat.reshape(xy.shape[:-1])

    def contains(self, xy) -> np.ndarray:
        """Whether points ``xy (..., 2)`` lie inside the corridor (``M <= 1``)."""
        return self.normalized_at(xy) <= 1.0

    def nearest_index(self, xy) -> int:
        """The index of the path point nearest to ``xy (2,)``."""
        return int(np.argmin(np.hypot(*(self.path - np.asarray(xy, dtype=float)).T)))

    def guide_targets(self, lookahead: float) -> np.ndarray:
        """For each guide point, the index of the guide point ``lookahead`` metres further on ``(G,)``."""
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.guide, axis=0).T))])
        return np.searchsorted(along, along + lookahead).clip(max=len(self.guide) - 1)

    def remaining_length(self, index: int) -> float:
        """Path length from point ``index`` to the goal [m]."""
        return float(np.hypot(*np.diff(self.path[index:], axis=0).T).sum())

    def target(self, xy, lookahead: float) -> np.ndarray:
        """The intermediate target ``(2,)``: the guide point ``lookahead`` metres on from the one nearest ``xy``."""
        i = int(np.argmin(np.hypot(*(self.guide - np.asarray(xy, dtype=float)).T)))
        return self.guide[self.guide_targets(lookahead)[i]]

    def theta_path(self, xy, lookahead: float) -> float:
        """Direction [rad] from ``xy`` to :meth:`target`."""
        t = self.target(xy, lookahead) - np.asarray(xy, dtype=float)
        return float(math.atan2(t[1], t[0]))


def normalized_corridor(grid: GridSpec, path: np.ndarray, radii: np.ndarray, chunk: int = 32) -> np.ndarray:
    """``M = min_i |p - c_i| / r_i`` at every cell centre ``(rows, cols)`` float32.

    The squared distance separates into a row and a column part, so a chunk of circles costs one broadcast
    add ``(C, rows, 1) + (C, 1, cols)``; the square root is taken once, of the minimum.
    """
    rows, cols = grid.shape
    xs = grid.origin[0] + (np.arange(cols) + 0.5) * grid.resolution
    ys = grid.origin[1] + (np.arange(rows) + 0.5) * grid.resolution
    best = np.full(grid.shape, np.inf, dtype=np.float32)
    for start in range(0, len(path), chunk):
        c, r2 = path[start:start + chunk], radii[start:start + chunk] ** 2
        dx2 = ((xs[None, :] - c[:, 0:1]) ** 2 / r2[:, None]).astype(np.float32)[:, None, :]
        dy2 = ((ys[None, :] - c[:, 1:2]) ** 2 / r2[:, None]).astype(np.float32)[:, :, None]
        np.minimum(best, (dx2 + dy2).min(axis=0), out=best)
    return np.sqrt(best)


def taut_path(path: np.ndarray, inside) -> np.ndarray:
    """``path (N, 2)`` with every corner cut that ``inside`` allows: greedily from the start, the farthest
    point whose straight segment has all its samples (one per half cell) ``inside(points (S, 2)) -> (S,) bool``.
    Returns the kept corners ``(C, 2)``, first and last point included."""
    path = np.asarray(path, dtype=float)
    corners, i = [path[0]], 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1:
            length = float(np.hypot(*(path[j] - path[i])))
            t = np.linspace(0.0, 1.0, max(2, int(length / 0.025) + 1))[:, None]
            if np.all(inside(path[i] + t * (path[j] - path[i]))):
                break
            j -= 1
        corners.append(path[j])
        i = j
    return np.asarray(corners)


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """A polyline ``(C, 2)`` resampled at ``spacing`` [m] along it (its ends kept) ``(S, 2)``."""
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    s = np.append(np.arange(0.0, along[-1], spacing), along[-1])
    return np.stack([np.interp(s, along, points[:, 0]), np.interp(s, along, points[:, 1])], axis=-1)


def build_corridor(costmap: Costmap, path: np.ndarray, min_radius: float = 0.05, spacing: float | None = None,
                   guide_limit: float = 0.5, max_radius: float | None = None, guide_clearance: float = 0.0) -> Corridor:
    """Fit circles along ``path`` ``(N, 2)`` on ``costmap`` and build the corridor.

    Args:
        costmap: its lethal cells give the clearance.
        path: from :func:`~mobipush.planning.voronoi.plan_path`.
        min_radius: circles never shrink below this [m] (a path that grazes an obstacle keeps a corridor).
        spacing: keep circles this far apart along the path [m] (default: one cell).
        guide_limit: the guide (:class:`Corridor`) stays where ``M <= guide_limit`` ...
        guide_clearance: ... and at least this far from obstacles [m] where it cuts a corner (where the path
            itself comes closer, the guide keeps to the path).
        max_radius: circles never grow beyond this [m] (None: the clearance however large). In open space the
            clearance-sized circles make the corridor metres wide, and C9 / C10 then hold nothing.
    """
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2 or not np.all(np.isfinite(path)):
        raise InputError(f"corridor path must be (N >= 2, 2) finite points, got shape {path.shape}")
    distance = clearance(costmap.occupied, costmap.grid.resolution)
    cells = costmap.grid.to_cell(path)
    inside = costmap.grid.contains(cells)
    rows = np.clip(cells[:, 0], 0, costmap.grid.shape[0] - 1)
    cols = np.clip(cells[:, 1], 0, costmap.grid.shape[1] - 1)
    radii = np.where(inside, distance[rows, cols], 0.0).clip(min=min_radius, max=max_radius)
    spacing = spacing or costmap.grid.resolution
    keep = [0]
    for i in range(1, len(path)):
        if np.hypot(*(path[i] - path[keep[-1]])) >= spacing or i == len(path) - 1:
            keep.append(i)
    path, radii = path[keep], radii[keep]
    corridor = Corridor(path, radii, costmap.grid, normalized_corridor(costmap.grid, path, radii))
    grid = costmap.grid

    def inside(points: np.ndarray) -> np.ndarray:
        ok = corridor.normalized_at(points) <= guide_limit
        if guide_clearance > 0:
            col = (points[:, 0] - grid.origin[0]) / grid.resolution - 0.5
            row = (points[:, 1] - grid.origin[1]) / grid.resolution - 0.5
            ok &= ndimage.map_coordinates(distance, [row, col], order=1, mode="nearest") >= guide_clearance
        return ok

    corners = taut_path(path, inside)
    return replace(corridor, guide=resample(corners, spacing))


def scene_costmap(scene, resolution: float = 0.05) -> Costmap:
    """The inflated costmap of a :class:`~mobipush.spec.scenes.Scene`'s obstacle rectangles on :func:`scene_grid`."""
    return Costmap.from_rectangles(scene_grid(scene.bounds, resolution), scene.obstacles)


def plan_corridor(costmap: Costmap, start, goal, voronoi: VoronoiGraph | None = None) -> Corridor:
    """Costmap to corridor in one call: the Voronoi path from ``start`` to ``goal`` and its corridor."""
    return build_corridor(costmap, plan_path(costmap, start, goal, voronoi))


def scene_grid(bounds: tuple[float, float, float, float], resolution: float = 0.05, margin: float = 0.3) -> GridSpec:
    """The grid over a scene's bounds ``(x_min, x_max, y_min, y_max)``, ``margin`` metres wider on each side."""
    x0, x1, y0, y1 = bounds
    return GridSpec.covering((x0 - margin, x1 + margin), (y0 - margin, y1 + margin), resolution)
