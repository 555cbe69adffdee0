"""The corridor planner node's logic: a map or a scan -> costmap -> pushing corridor, replanned when needed.

Maps arrive as ``nav_msgs/OccupancyGrid`` values (0-100, -1 unknown; occupied from ``occupied_threshold`` on,
as ROS's map_server reads them), scans as a ``sensor_msgs/LaserScan`` with the robot's pose
(:meth:`~mobipush.planning.costmap.Costmap.from_scan`, on a fixed grid). The corridor is replanned for a new
goal, a changed costmap, or an object that left it (``M > replan_margin``), from the object's position and
heading (:func:`~mobipush.planning.route.plan_route`, the controller's way round obstacles).

Published corridors are ``OccupancyGrid`` values too: ``round(50 M)`` clipped at 100, so 0 is the path, 50 the
corridor's edge and 100 twice as far out or more (:func:`corridor_grid_values`). Costmaps go out with costmap_2d's
translation (:func:`~mobipush.planning.costmap.to_occupancy_grid`) and come back by :func:`costmap_from_occupancy`.
"""

from __future__ import annotations

import numpy as np

from mobipush.errors import InputError
from mobipush.planning.corridor import Corridor, build_corridor
from mobipush.planning.costmap import INSCRIBED, LETHAL, UNKNOWN, Costmap, InflationConfig, inflate
from mobipush.planning.grid import GridSpec
from mobipush.planning.route import plan_route
from mobipush.planning.voronoi import PlanningError, voronoi_graph

OCCUPIED_THRESHOLD = 65
"""OccupancyGrid values from this on are obstacles (map_server's ``occupied_thresh`` 0.65)."""


def occupancy_array(values, grid: GridSpec) -> np.ndarray:
    """A message's row-major ``data`` as ``(rows, cols)`` int8, checked against the grid's shape."""
    arr = np.asarray(values, dtype=np.int16)
    if arr.size != grid.shape[0] * grid.shape[1]:
        raise InputError(f"occupancy grid has {arr.size} cells, expected {grid.shape[0]} x {grid.shape[1]}")
    return arr.reshape(grid.shape)


def costmap_from_map(values, grid: GridSpec, inflation: InflationConfig | None = None) -> Costmap:
    """The inflated costmap of a map (``OccupancyGrid`` values): cells at ``OCCUPIED_THRESHOLD`` or more are lethal,
    unknown ones (-1) free."""
    occupied = occupancy_array(values, grid) >= OCCUPIED_THRESHOLD
    return Costmap(grid, inflate(occupied, grid.resolution, inflation), occupied)


def costmap_from_occupancy(values, grid: GridSpec) -> Costmap:
    """A costmap published with :func:`~mobipush.planning.costmap.to_occupancy_grid`, back as costmap_2d costs:
    exact for free (0), inscribed (99), lethal (100) and unknown (-1), within one step of 251/97 in between."""
    v = occupancy_array(values, grid).astype(np.int64)
    costs = np.where(v <= 0, 0, 1 + np.round((v - 1) * 251 / 97)).astype(np.int64)
    costs = np.where(v == 99, INSCRIBED, costs)
    costs = np.where(v >= 100, LETHAL, costs)
    costs = np.where(v < 0, UNKNOWN, costs)
    return Costmap(grid, costs.astype(np.uint8), costs == LETHAL)


def corridor_grid_values(corridor: Corridor) -> np.ndarray:
    """``(rows, cols)`` int8: ``round(50 M)`` clipped to 0-100 (0 on the path, 50 at the corridor's edge)."""
    return np.clip(np.round(50.0 * corridor.normalized), 0, 100).astype(np.int8)


class CorridorService:
    """Holds the costmap, the goal and the corridor; plans when something changed.

    Args:
        replan_margin: replan once the object's ``M`` exceeds this (1: the corridor's edge).
    """

    def __init__(self, replan_margin: float = 1.0):
        self.replan_margin = replan_margin
        self.costmap: Costmap | None = None
        self.goal: np.ndarray | None = None
        self.corridor: Corridor | None = None
        self.plans = 0
        self.failures = 0
        self.last_error: str | None = None
        self._stale = True
        self._voronoi = None

    def set_costmap(self, costmap: Costmap) -> bool:
        """A new costmap; True when its costs changed (the corridor is then replanned at the next update)."""
        old = self.costmap
        if old is not None and old.grid == costmap.grid and np.array_equal(old.costs, costmap.costs):
            return False
        self.costmap, self._voronoi, self._stale = costmap, voronoi_graph(costmap), True
        return True

    def set_goal(self, goal) -> None:
        goal = np.asarray(goal, dtype=float)
        if goal.shape != (2,) or not np.all(np.isfinite(goal)):
            raise InputError(f"corridor goal must be two finite numbers, got {goal.tolist()}")
        if self.goal is None or not np.allclose(goal, self.goal):
            self.goal, self._stale = goal, True

    def update(self, object_xy, heading: float | None = None) -> Corridor | None:
        """The corridor to publish now (a new plan) for the object at ``object_xy`` heading ``heading`` [rad],
        or None when the current one still holds or none can be made (then ``last_error`` says why and the old
        corridor stays)."""
        if self.costmap is None or self.goal is None:
            return None
        xy = np.asarray(object_xy, dtype=float)
        if not self._stale and self.corridor is not None and float(self.corridor.normalized_at(xy)) <= self.replan_margin:
            return None
        try:
            corridor = build_corridor(self.costmap, plan_route(self.costmap, xy, self.goal, self._voronoi, heading))
        except (PlanningError, InputError) as err:
            self.failures += 1
            self.last_error = str(err)
            self._stale = False
            return None
        self.corridor, self._stale, self.last_error = corridor, False, None
        self.plans += 1
        return corridor
