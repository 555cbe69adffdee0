"""Time the planning pipeline of section 4.1.3, costmap to corridor, on one core.

For a 10 x 6 m map at 0.05 m with eight rectangular obstacles (drawn from a seed) and for the shipped scenes:
the inflated costmap, the Voronoi graph, the way (A* paths: the shortest and the one along an object heading
of 0.4 rad, as the controller plans it), the corridor (circles, ``M``, guide) and the corridor cost's fields
(geodesic cost-to-go, ``theta_path``), as the controller replans them. Prints the median of
``--repeats`` runs of each stage and writes them as JSON.

    python benchmarks/planning_speed.py --repeats 20 --out results/obstacles/planning_speed.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from mobipush.core.source import commit_record


def _median_ms(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(1e3 * (time.perf_counter() - start))
    return float(np.median(times)), out


def time_pipeline(bounds, obstacles, start, goal, repeats: int) -> dict:
    from mobipush.control.corridor_cost import CorridorWeights, corridor_fields
    from mobipush.planning import Costmap, build_corridor, plan_route, scene_grid, voronoi_graph

    grid = scene_grid(bounds, margin=0.0)
    costmap_ms, costmap = _median_ms(lambda: Costmap.from_rectangles(grid, obstacles), repeats)
    voronoi_ms, voronoi = _median_ms(lambda: voronoi_graph(costmap), repeats)
    path_ms, path = _median_ms(lambda: plan_route(costmap, start, goal, voronoi, heading=0.4), repeats)
    shape = CorridorWeights()
    corridor_ms, corridor = _median_ms(lambda: build_corridor(costmap, path, guide_clearance=shape.guide_clearance),
                                       repeats)
    fields_ms, _ = _median_ms(lambda: corridor_fields(costmap, corridor, np.asarray(goal), CorridorWeights()), repeats)
    return {"cells": list(grid.shape), "costmap_ms": round(costmap_ms, 1), "voronoi_ms": round(voronoi_ms, 1),
            "path_ms": round(path_ms, 1), "corridor_ms": round(corridor_ms, 1), "fields_ms": round(fields_ms, 1),
            "costmap_to_corridor_ms": round(costmap_ms + voronoi_ms + path_ms + corridor_ms, 1),
            "replan_ms": round(path_ms + corridor_ms + fields_ms, 1)}


def random_rectangles(seed: int, count: int = 8):
    from mobipush.scenes import Obstacle

    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        centre = rng.uniform((1.0, -2.5), (9.0, 2.5))
        if np.hypot(*centre) < 1.2 or np.hypot(*(centre - (9.5, 0.0))) < 1.0:
            continue  # keep the start and the goal free
        out.append(Obstacle(tuple(centre), tuple(rng.uniform(0.3, 0.9, 2)), float(rng.uniform(0, np.pi))))
    return tuple(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    from mobipush.scenes import SHIPPED_SCENES, load_scene

    result = {"command": "python benchmarks/planning_speed.py " + " ".join(
        f"--{k} {v}" for k, v in vars(args).items() if v is not None),
        **commit_record(),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, one thread", "maps": {}}
    result["maps"]["10x6 m, 8 random rectangles"] = time_pipeline(
        (-0.5, 9.5, -3.0, 3.0), random_rectangles(args.seed), (0.0, 0.0), (9.0, 0.0), args.repeats)
    for name in SHIPPED_SCENES:
        scene = load_scene(name)
        result["maps"][name] = time_pipeline(scene.bounds, scene.obstacles, (0.0, 0.0), scene.goals[0], args.repeats)
    for name, row in result["maps"].items():
        print(f"{name:>30}: {row}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
