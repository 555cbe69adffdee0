"""Obstacle-aware planning (section 4.1.3), without the simulator: grids, costmap_2d costmaps, the
generalized Voronoi diagram with A*, and the pushing corridor."""

from mobipush.planning.corridor import (
    Corridor,
    build_corridor,
    normalized_corridor,
    plan_corridor,
    scene_costmap,
    scene_grid,
)
from mobipush.planning.costmap import (
    INSCRIBED,
    LETHAL,
    UNKNOWN,
    Costmap,
    InflationConfig,
    clearance,
    inflate,
    occupancy_from_scan,
    rasterize_rectangles,
    to_occupancy_grid,
)
from mobipush.planning.grid import GridSpec
from mobipush.planning.route import plan_route, route_score
from mobipush.planning.voronoi import PlanningError, VoronoiGraph, plan_path, voronoi_graph

__all__ = ["INSCRIBED", "LETHAL", "UNKNOWN", "Corridor", "Costmap", "GridSpec", "InflationConfig", "PlanningError",
           "VoronoiGraph", "build_corridor", "clearance", "inflate", "normalized_corridor", "occupancy_from_scan",
           "plan_corridor", "plan_path", "plan_route", "rasterize_rectangles", "route_score", "scene_costmap",
           "scene_grid", "to_occupancy_grid", "voronoi_graph"]
