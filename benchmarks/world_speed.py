"""Simulated seconds per wall second for one world on one core.

    python benchmarks/world_speed.py [--seconds 60] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import time

from mobipush.world import Scenario, World


def measure(seconds: float, obj: str = "box") -> dict:
    world = World(Scenario(obj=obj, seed=0))
    world.reset(goal=(3.0, 0.0), contact_offset=0.05)
    steps = round(seconds / world.control_dt)
    start = time.perf_counter()
    for k in range(steps):
        world.step((0.4, 0.3 * math.sin(0.05 * k)))
        if k % 150 == 149:  # keep the robot pushing: restart the episode every 15 s
            world.reset(goal=(3.0, 0.0), contact_offset=0.05)
    wall = time.perf_counter() - start
    return {"object": obj, "sim_seconds": seconds, "wall_seconds": round(wall, 3),
            "real_time_factor": round(seconds / wall, 1), "physics_dt": world.sim_dt,
            "control_steps_per_second": round(steps / wall, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    results = [measure(args.seconds, obj) for obj in ("box", "cylinder")]
    if args.json:
        print(json.dumps(results))
    else:
        for r in results:
            print(f"{r['object']:>9}: {r['real_time_factor']:7.1f}x real time "
                  f"({r['control_steps_per_second']:.0f} control steps/s, physics dt {r['physics_dt']} s)")


if __name__ == "__main__":
    main()
