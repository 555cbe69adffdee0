"""The generalized Voronoi diagram (GVD) of a costmap's free space and the A* path along it (section 4.1.3).

The GVD is the set of free cells equidistant from two different obstacles: a distance transform that also
returns each cell's nearest obstacle cell, obstacle components labelled (the map border counts as one), and
the cells where the nearest component changes from one neighbour to the next. An obstacle that touches a
wall is one component with it, so the medial axis of the free space (the cells equidistant from two points
of the same component) joins them; the union is thinned to one cell (scikit-image). Start and goal join the
diagram by straight, collision-free segments to their nearest diagram cells; A* (networkx) finds the
shortest way along it. Following the GVD keeps a path as far from obstacles as the space allows, which is
what a pushed object needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import networkx as nx
import numpy as np
from scipy import ndimage
from skimage.draw import line as draw_line
from skimage.morphology import medial_axis, skeletonize

from mobipush.errors import InputError
from mobipush.planning.costmap import INSCRIBED, Costmap
from mobipush.planning.grid import GridSpec

_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))


class PlanningError(InputError):
    """A goal or start in an obstacle, or no way between them: bad input, reported with its reason."""


@dataclass(frozen=True)
class VoronoiGraph:
    """The GVD of a costmap.

    Attributes:
        mask: ``(rows, cols)`` bool: the diagram's cells (one cell wide).
        clearance: ``(rows, cols)`` distance of each cell centre to the nearest obstacle cell [m].
        graph: networkx graph over the diagram's cells ``(row, col)``, edges weighted by length [m].
    """

    mask: np.ndarray
    clearance: np.ndarray
    graph: nx.Graph


def _labelled_obstacles(occupied: np.ndarray) -> np.ndarray:
    """Obstacle components labelled 1..n (8-connected), with the map border as a component of its own."""
    padded = np.pad(occupied, 1, constant_values=True)  # the border: an obstacle all round
    labels, _ = ndimage.label(padded, structure=np.ones((3, 3), dtype=int))
    return labels


def voronoi_graph(costmap: Costmap, min_clearance: float | None = None) -> VoronoiGraph:
    """The GVD of ``costmap``'s free space; cells closer than ``min_clearance`` [m] to an obstacle are left out
    (default: the costmap's inscribed cells, where the robot's centre cannot go)."""
    occupied = costmap.occupied
    labels = _labelled_obstacles(occupied)
    padded_free = labels == 0
    distance, (ri, ci) = ndimage.distance_transform_edt(padded_free, return_indices=True)
    nearest = labels[ri, ci][1:-1, 1:-1]
    clearance = distance[1:-1, 1:-1] * costmap.grid.resolution
    free = ~occupied
    boundary = np.zeros_like(free)
    for dr, dc in _NEIGHBOURS:  # a cell is on the diagram where its nearest component differs from a neighbour's
        a = nearest[max(dr, 0):nearest.shape[0] + min(dr, 0), max(dc, 0):nearest.shape[1] + min(dc, 0)]
        b = nearest[max(-dr, 0):nearest.shape[0] + min(-dr, 0), max(-dc, 0):nearest.shape[1] + min(-dc, 0)]
        differs = a != b
        boundary[max(dr, 0):nearest.shape[0] + min(dr, 0), max(dc, 0):nearest.shape[1] + min(dc, 0)] |= differs
    allowed = free & (costmap.costs < INSCRIBED) if min_clearance is None else free & (clearance >= min_clearance)
    ridge = medial_axis(padded_free, rng=0)[1:-1, 1:-1]  # seeded: its tie-breaking is random otherwise
    mask = skeletonize((boundary | ridge) & allowed)
    return VoronoiGraph(mask, clearance, _grid_graph(mask, costmap.grid.resolution))


def _grid_graph(mask: np.ndarray, resolution: float) -> nx.Graph:
    graph = nx.Graph()
    cells = list(zip(*np.nonzero(mask)))
    graph.add_nodes_from((int(r), int(c)) for r, c in cells)
    rows, cols = mask.shape
    for r, c in cells:
        for dr, dc in _NEIGHBOURS:
            rr, cc = r + dr, c + dc
            if 0 <= rr < rows and 0 <= cc < cols and mask[rr, cc]:
                graph.add_edge((int(r), int(c)), (int(rr), int(cc)), weight=resolution * math.hypot(dr, dc))
    return graph


def _segment_free(costmap: Costmap, a: tuple[int, int], b: tuple[int, int]) -> bool:
    rr, cc = draw_line(a[0], a[1], b[0], b[1])
    return bool(np.all(costmap.costs[rr, cc] < INSCRIBED))


def _xy(values) -> str:
    """``(1.5, -0.25)``: a point (or range) for a message, to the millimetre."""
    return "(" + ", ".join(f"{float(v):.3f}".rstrip("0").rstrip(".") for v in values) + ")"


def _check_point(costmap: Costmap, xy, what: str) -> tuple[int, int]:
    cell = costmap.grid.to_cell(xy)
    if not costmap.grid.contains(cell):
        raise PlanningError(f"{what} {_xy(xy)} is off the map (x {_xy(costmap.grid.extent[0:2])}, "
                            f"y {_xy(costmap.grid.extent[2:4])})")
    if costmap.costs[cell[0], cell[1]] >= INSCRIBED:
        raise PlanningError(f"{what} {_xy(xy)} is inside an obstacle or its inscribed inflation")
    return int(cell[0]), int(cell[1])


def _attach(costmap: Costmap, vor: VoronoiGraph, cell: tuple[int, int]) -> tuple[int, int] | None:
    """The nearest diagram cell that a straight free segment reaches from ``cell``, or None."""
    nodes = np.array(list(vor.graph.nodes)) if vor.graph.number_of_nodes() else np.zeros((0, 2), dtype=int)
    if len(nodes) == 0:
        return None
    order = np.argsort(np.hypot(nodes[:, 0] - cell[0], nodes[:, 1] - cell[1]))
    for i in order[:400]:
        node = (int(nodes[i, 0]), int(nodes[i, 1]))
        if _segment_free(costmap, cell, node):
            return node
    return None


def plan_path(costmap: Costmap, start, goal, vor: VoronoiGraph | None = None) -> np.ndarray:
    """The path ``(N, 2)`` in W [m] from ``start`` to ``goal`` along the GVD (cell centres, start and goal
    themselves at the ends).

    Raises:
        PlanningError: start or goal off the map or in an obstacle's inscribed inflation, or no way between.
    """
    vor = vor or voronoi_graph(costmap)
    start_cell, goal_cell = _check_point(costmap, start, "start"), _check_point(costmap, goal, "goal")
    cells = None
    entry, exit_ = _attach(costmap, vor, start_cell), _attach(costmap, vor, goal_cell)
    if entry is not None and exit_ is not None:
        resolution = costmap.grid.resolution
        try:
            middle = nx.astar_path(vor.graph, entry, exit_, weight="weight",
                                   heuristic=lambda a, b: resolution * math.hypot(a[0] - b[0], a[1] - b[1]))
            cells = [start_cell, *middle, goal_cell]
        except nx.NetworkXNoPath:
            cells = None
    if cells is None:  # no diagram to follow: a straight free way will do
        if not _segment_free(costmap, start_cell, goal_cell):
            raise PlanningError(f"goal {_xy(goal)} cannot be reached from {_xy(start)}: "
                                "the free space between them is not connected")
        cells = [start_cell, goal_cell]
    return _to_path(costmap.grid, cells, start, goal)


def _to_path(grid: GridSpec, cells: list[tuple[int, int]], start, goal) -> np.ndarray:
    """Cell sequence -> points in W, densified along straight joins (at most one cell apart)."""
    points = [np.asarray(start, dtype=float)]
    centres = grid.to_world(np.array(cells))[1:-1]
    for p in [*centres, np.asarray(goal, dtype=float)]:
        gap = float(np.hypot(*(p - points[-1])))
        steps = max(1, int(math.ceil(gap / grid.resolution)))
        for k in range(1, steps + 1):
            points.append(points[-1] + (p - points[-1]) * (1.0 / (steps - k + 1)))
    return np.array(points)
