"""Costmaps as ROS costmap_2d builds them: obstacles, the robot's inscribed radius, exponential inflation.

Costs (uint8): 254 lethal (inside an obstacle), 253 inscribed (within the robot's inscribed radius of one,
so the robot's centre there means a collision), ``252 * exp(-k (d - r_inscribed))`` (truncated to an integer)
out to ``ceil(inflation_radius / resolution)`` cells, 0 beyond, 255 unknown. ``d`` is the distance between cell
centres [m]. These are costmap_2d's rules (ROS 1 navigation's ``costmap_2d/src/inflation_layer.cpp`` and nav2's
``nav2_costmap_2d/plugins/inflation_layer.cpp``): the inflation reaches whole cells, so a cell a little beyond the
radius but within its last cell is still inflated (at 0.52 m and 0.05 m cells, out to 0.55 m), and unknown cells
stay unknown unless the cost reaching them is inscribed or lethal (``inflate_unknown: false``, the default). One
difference: the distance to the nearest obstacle is the exact Euclidean distance transform, where costmap_2d
propagates each obstacle's cells outwards and can give a cell a slightly farther source; a cost here is never
below costmap_2d's (the bound its ``testInflationOrderCorrectness`` checks). ``tests/test_costmap_conformance.py``
ports the upstream inflation tests' hand cases. :func:`to_occupancy_grid` gives the ``nav_msgs/OccupancyGrid``
form (int8 0-100, -1).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy import ndimage
from skimage.draw import line as draw_line

from mobipush.errors import InputError
from mobipush.planning.grid import GridSpec

FREE = 0
INSCRIBED = 253
LETHAL = 254
UNKNOWN = 255


class RectangleLike(Protocol):
    """A static rectangular obstacle (``mobipush.world.Obstacle`` is one)."""

    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float


@dataclass(frozen=True)
class InflationConfig:
    """costmap_2d's inflation layer.

    Args:
        inscribed_radius: the robot's inscribed radius [m] (Husky: half its 0.67 m width).
        inflation_radius: costs fall to 0 beyond this distance from an obstacle [m].
        cost_scaling_factor: ``k`` of ``252 exp(-k (d - r_inscribed))`` [1/m].
        inflate_unknown: whether an inflated cost below the inscribed value overwrites an unknown cell
            (costmap_2d's ``inflate_unknown``, false by default: such cells stay unknown).
    """

    inscribed_radius: float = 0.335
    inflation_radius: float = 1.0
    cost_scaling_factor: float = 3.0
    inflate_unknown: bool = False

    def __post_init__(self) -> None:
        for name in ("inscribed_radius", "inflation_radius", "cost_scaling_factor"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"inflation {name}={value} must be >= 0")
        if self.inflation_radius < self.inscribed_radius:
            raise InputError(f"inflation_radius={self.inflation_radius} is below inscribed_radius="
                             f"{self.inscribed_radius}")
        if not isinstance(self.inflate_unknown, bool):
            raise InputError(f"inflation inflate_unknown={self.inflate_unknown!r} must be true or false")

    def cells(self, resolution: float) -> int:
        """How many cells out the inflation reaches: costmap_2d's ``ceil(inflation_radius / resolution)``."""
        return max(0, math.ceil(self.inflation_radius / resolution))


def rasterize_rectangles(grid: GridSpec, obstacles: Iterable[RectangleLike]) -> np.ndarray:
    """``(rows, cols)`` bool: cells whose centre lies inside one of the (rotated) rectangles."""
    x, y = grid.centres()
    occupied = np.zeros(grid.shape, dtype=bool)
    for ob in obstacles:
        c, s = math.cos(ob.yaw), math.sin(ob.yaw)
        dx, dy = x - ob.center[0], y - ob.center[1]
        u, v = c * dx + s * dy, -s * dx + c * dy  # in the rectangle's frame
        occupied |= (np.abs(u) <= 0.5 * ob.size[0] + 1e-9) & (np.abs(v) <= 0.5 * ob.size[1] + 1e-9)
    return occupied


def occupancy_from_scan(grid: GridSpec, pose, angles, ranges, max_range: float,
                        join_gap: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Occupied and unknown cells ``(rows, cols)`` bool each from one 2D laser scan.

    Args:
        grid: the map's grid.
        pose: ``(x, y, theta)`` of the scanner in W.
        angles: ``(B,)`` beam angles in the scanner frame [rad].
        ranges: ``(B,)`` measured ranges [m]; ``inf``, NaN or ``>= max_range`` means no return.
        max_range: the scanner's range [m].
        join_gap: returns of neighbouring beams closer than this [m] are joined by a line of occupied cells
            (far from the scanner the beams fan out, and a wall would otherwise be a dotted line that the
            Voronoi diagram threads between).

    Each beam clears the cells it crosses (Bresenham) and marks the cell of its return occupied; cells no
    beam crosses stay unknown. A return seen by one beam wins over the clearing of another.
    """
    angles, ranges = np.asarray(angles, dtype=float), np.asarray(ranges, dtype=float)
    if angles.shape != ranges.shape or angles.ndim != 1:
        raise InputError(f"scan angles {angles.shape} and ranges {ranges.shape} must be matching 1-D arrays")
    x, y, theta = (float(v) for v in pose)
    hit = np.isfinite(ranges) & (ranges < max_range)
    reach = np.where(hit, ranges, max_range)
    ends = np.stack([x + reach * np.cos(theta + angles), y + reach * np.sin(theta + angles)], axis=1)
    start = grid.to_cell((x, y))
    end_cells = grid.to_cell(ends)
    seen = np.zeros(grid.shape, dtype=bool)
    occupied = np.zeros(grid.shape, dtype=bool)
    rows, cols = grid.shape
    for end, is_hit in zip(end_cells, hit):
        rr, cc = draw_line(int(start[0]), int(start[1]), int(end[0]), int(end[1]))
        keep = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        seen[rr[keep], cc[keep]] = True
        if is_hit and grid.contains(end):
            occupied[end[0], end[1]] = True
    step = angles[1] - angles[0] if len(angles) > 1 else 0.0
    wrap_step = math.remainder(float(angles[0] - angles[-1]), 2 * math.pi)
    full_circle = len(angles) > 2 and abs(wrap_step - step) < 1e-6  # then the last and first beams are neighbours
    for i in range(len(ends) if full_circle else len(ends) - 1):  # join neighbouring returns into segments
        j = (i + 1) % len(ends)
        if hit[i] and hit[j] and np.hypot(*(ends[i] - ends[j])) <= join_gap:
            rr, cc = draw_line(int(end_cells[i][0]), int(end_cells[i][1]), int(end_cells[j][0]), int(end_cells[j][1]))
            keep = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
            occupied[rr[keep], cc[keep]] = True
    return occupied, ~seen & ~occupied


def inflate(occupied: np.ndarray, resolution: float, config: InflationConfig | None = None,
            unknown: np.ndarray | None = None) -> np.ndarray:
    """costmap_2d costs ``(rows, cols)`` uint8 from an occupancy ``(rows, cols)`` bool (module docstring).

    Args:
        occupied: lethal cells.
        resolution: cell size [m].
        config: the inflation settings.
        unknown: cells never observed: they stay 255 unless the cost reaching them is inscribed or more (or,
            with ``config.inflate_unknown``, any cost above 0).
    """
    config = config or InflationConfig()
    occupied = np.asarray(occupied, dtype=bool)
    costs = np.zeros(occupied.shape, dtype=np.uint8)
    if occupied.any():
        cells = ndimage.distance_transform_edt(~occupied)  # to the nearest lethal cell's centre [cells]
        d = cells * resolution
        ring = (d > config.inscribed_radius) & (cells <= config.cells(resolution))
        costs[ring] = ((INSCRIBED - 1) * np.exp(-config.cost_scaling_factor * (d[ring] - config.inscribed_radius))
                       ).astype(np.uint8)
        costs[(d <= config.inscribed_radius) & ~occupied] = INSCRIBED
        costs[occupied] = LETHAL
    if unknown is not None:
        reached = costs > FREE if config.inflate_unknown else costs >= INSCRIBED
        costs[np.asarray(unknown, dtype=bool) & ~reached] = UNKNOWN
    return costs


def to_occupancy_grid(costs: np.ndarray) -> np.ndarray:
    """costmap_2d's translation to ``nav_msgs/OccupancyGrid`` values, int8 ``(rows, cols)``: 0 -> 0,
    1..252 -> 1 + 97 (c - 1) / 251, 253 -> 99, 254 -> 100, 255 -> -1 (unknown)."""
    costs = np.asarray(costs, dtype=np.int64)
    out = np.where(costs == 0, 0, 1 + (97 * (costs - 1)) // 251)
    out = np.where(costs == INSCRIBED, 99, out)
    out = np.where(costs == LETHAL, 100, out)
    out = np.where(costs == UNKNOWN, -1, out)
    return out.astype(np.int8)


def clearance(occupied: np.ndarray, resolution: float) -> np.ndarray:
    """``(rows, cols)`` distance [m] from each cell centre to the nearest obstacle's edge: to the nearest
    lethal cell centre, or to the map's border beyond the last cells, less half a cell (0 in obstacles)."""
    padded = np.pad(~np.asarray(occupied, dtype=bool), 1, constant_values=False)  # the border: an obstacle
    d = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * resolution
    return np.where(np.asarray(occupied, dtype=bool), 0.0, np.maximum(d - 0.5 * resolution, 0.0))


@dataclass(frozen=True)
class Costmap:
    """An inflated costmap on a grid.

    Attributes:
        grid: where it lies in W.
        costs: ``(rows, cols)`` uint8 costmap_2d costs.
        occupied: ``(rows, cols)`` bool lethal cells.
    """

    grid: GridSpec
    costs: np.ndarray
    occupied: np.ndarray

    @classmethod
    def from_rectangles(cls, grid: GridSpec, obstacles: Iterable[RectangleLike],
                        config: InflationConfig | None = None) -> Costmap:
        """The costmap of known obstacles (a scene's)."""
        occupied = rasterize_rectangles(grid, obstacles)
        return cls(grid, inflate(occupied, grid.resolution, config), occupied)

    @classmethod
    def from_scan(cls, grid: GridSpec, pose, angles, ranges, max_range: float,
                  config: InflationConfig | None = None) -> tuple[Costmap, np.ndarray]:
        """The costmap of one laser scan, and its unknown cells ``(rows, cols)`` bool. Unknown space counts as
        free for planning (costmap_2d's ``track_unknown_space: false``): what the scan cannot see is not an
        obstacle until a later scan says so, which is when the planner replans."""
        occupied, unknown = occupancy_from_scan(grid, pose, angles, ranges, max_range)
        return cls(grid, inflate(occupied, grid.resolution, config), occupied), unknown

    def cost_at(self, xy) -> np.ndarray:
        """Costs at points ``xy (..., 2)`` in W; points off the map are lethal."""
        cells = self.grid.to_cell(xy)
        inside = self.grid.contains(cells)
        rows = np.clip(cells[..., 0], 0, self.grid.shape[0] - 1)
        cols = np.clip(cells[..., 1], 0, self.grid.shape[1] - 1)
        return np.where(inside, self.costs[rows, cols], LETHAL).astype(np.uint8)

    def message_data(self) -> dict:
        """What a ``nav_msgs/OccupancyGrid`` needs: row-major int8 ``data``, ``width``, ``height``,
        ``resolution`` and the ``origin`` position (orientation: identity)."""
        rows, cols = self.grid.shape
        return {"data": to_occupancy_grid(self.costs).reshape(-1).tolist(), "width": cols, "height": rows,
                "resolution": self.grid.resolution, "origin": [self.grid.origin[0], self.grid.origin[1], 0.0]}
