"""The way round the obstacles for a pushed object: the shortest Voronoi path, or one that first follows the
object's heading, chosen by length and by how far the object would have to turn at the start.

Where an obstacle can be passed either way, the shortest path ignores how the object lies: a box that points
up-left and is pushed right of its centre drifts left, and turning it half a radian the other way against the
corridor cost stalls it at the obstacle's face. :func:`plan_route` therefore also plans a way that starts by
pushing ``probe`` metres straight along the heading, and :func:`route_score` weighs each way by its length plus
``heading_weight`` per radian its first ``probe`` metres turn from the heading.
"""

from __future__ import annotations

import numpy as np

from mobipush.geometry import wrap_angle
from mobipush.planning.costmap import Costmap
from mobipush.planning.voronoi import PlanningError, VoronoiGraph, plan_path, voronoi_graph

HEADING_WEIGHT = 1.0
"""[m/rad] of :func:`route_score`, chosen on tuning seeds 20016-20047 of both clutter scenes (README, "Pushing
between obstacles")."""
HEADING_PROBE = 1.5
"""[m]: how far along a way its initial direction is taken, and how long the straight start of the heading's
way is at most."""
PROBE_CLEARANCE = 0.7
"""[m]: the straight start keeps this far from obstacles (the corridor guide's clearance: room for the box and
the bumper); where the full length would come closer, half of it is tried."""


def path_length(path: np.ndarray) -> float:
    """Length [m] of a polyline ``(N, 2)``."""
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


def initial_direction(path: np.ndarray, probe: float) -> float | None:
    """Direction [rad] from the first point of ``path (N, 2)`` to its point ``probe`` metres along it (its end
    if it is shorter), or None for a path that goes nowhere."""
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    i = min(int(np.searchsorted(along, probe)), len(path) - 1)
    d = path[i] - path[0]
    return None if not np.any(d) else float(np.arctan2(d[1], d[0]))


def route_score(path: np.ndarray, heading: float | None, heading_weight: float = HEADING_WEIGHT,
                probe: float = HEADING_PROBE) -> float:
    """Length [m] of ``path (N, 2)`` plus ``heading_weight`` [m/rad] times the angle [rad] between its
    :func:`initial_direction` and the object's ``heading`` (no heading, or a zero weight: the length)."""
    length = path_length(path)
    direction = initial_direction(path, probe)
    if heading is None or heading_weight <= 0 or direction is None:
        return length
    return length + heading_weight * abs(float(wrap_angle(direction - heading)))


def straight_clearance(voronoi: VoronoiGraph, grid, a, b) -> float:
    """The least clearance [m] (distance to the nearest obstacle cell) along the segment from ``a`` to ``b`` in W,
    sampled every half cell (0 where it leaves the map)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    samples = max(2, int(np.ceil(2 * np.hypot(*(b - a)) / grid.resolution)) + 1)
    cells = grid.to_cell(np.linspace(a, b, samples))
    if not np.all(grid.contains(cells)):
        return 0.0
    return float(voronoi.clearance[cells[:, 0], cells[:, 1]].min())


def plan_route(costmap: Costmap, start, goal, voronoi: VoronoiGraph | None = None, heading: float | None = None,
               heading_weight: float = HEADING_WEIGHT, probe: float = HEADING_PROBE,
               probe_clearance: float = PROBE_CLEARANCE) -> np.ndarray:
    """The better-scored (:func:`route_score`) of two ways ``(N, 2)`` in W from ``start`` to ``goal``: the
    shortest Voronoi path (:func:`~mobipush.planning.voronoi.plan_path`), and, given the object's ``heading``
    [rad], a straight push along it followed by the Voronoi path from its end. The straight push is ``probe``
    metres long, or half that where the full length would come closer than ``probe_clearance`` to an obstacle
    (none where both would, or where the goal is nearer than ``probe``).

    Raises:
        PlanningError: start or goal off the map or in an obstacle's inscribed inflation, or no way between.
    """
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    voronoi = voronoi or voronoi_graph(costmap)
    shortest = plan_path(costmap, start, goal, voronoi)
    if heading is None or not np.isfinite(heading) or heading_weight <= 0 or np.hypot(*(goal - start)) <= probe:
        return shortest
    direction = np.array([np.cos(heading), np.sin(heading)])
    ahead = next((start + length * direction for length in (probe, probe / 2)
                  if straight_clearance(voronoi, costmap.grid, start, start + length * direction) >= probe_clearance),
                 None)
    if ahead is None:
        return shortest
    try:
        rest = plan_path(costmap, ahead, goal, voronoi)
    except PlanningError:
        return shortest
    straight = np.linspace(start, ahead, max(2, int(np.ceil(np.hypot(*(ahead - start)) / costmap.grid.resolution)) + 1))
    probed = np.vstack([straight[:-1], rest])
    if route_score(probed, heading, heading_weight, probe) < route_score(shortest, heading, heading_weight, probe):
        return probed
    return shortest
