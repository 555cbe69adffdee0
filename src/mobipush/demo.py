"""``mobipush demo``: a scripted push in the default world, written out as pictures and metrics.

Until the learned controller is in place the demo drives a fixed straight-then-turning command
profile; it exercises the world, the renderer and the plotting helper end to end.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mobipush.world import Scenario, World
from mobipush.world.plot import plot_trajectory

DEMO_GOAL = (3.0, 0.0)
DEMO_SPEED = 0.3


def scripted_push(world: World, seconds: float, speed: float = DEMO_SPEED) -> tuple[np.ndarray, np.ndarray]:
    """Push straight at ``speed`` for ``seconds``; returns robot ``(T, 5)`` and object ``(T, 6)`` states."""
    state = world.state
    robots, objects = [state.robot], [state.object]
    for _ in range(int(round(seconds / world.control_dt))):
        state = world.step((speed, 0.0))
        robots.append(state.robot)
        objects.append(state.object)
    return np.array(robots), np.array(objects)


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def run_scripted_demo(out: Path, seconds: float = 6.0, seed: int = 0) -> dict:
    """Run the scripted push, save ``render.png``, ``trajectory.png`` and ``metrics.json`` in ``out``."""
    from mobipush.world.render import TopDownRenderer

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    world = World(Scenario(obj="box", seed=seed))
    world.reset(goal=DEMO_GOAL)
    start = time.perf_counter()
    robots, objects = scripted_push(world, seconds)
    wall = time.perf_counter() - start
    with TopDownRenderer(world, width=800, height=500) as renderer:
        image = renderer.render()
    plt.imsave(out / "render.png", image)

    fig, ax = plt.subplots(figsize=(8, 4))
    plot_trajectory(ax, robots, objects, world.spec, goal=DEMO_GOAL)
    ax.set_title(f"Scripted straight push at {DEMO_SPEED} m/s for {seconds:.0f} s")
    fig.tight_layout()
    fig.savefig(out / "trajectory.png", dpi=120)
    plt.close(fig)

    final = objects[-1]
    metrics = {
        "object_distance_pushed_m": round(float(np.linalg.norm(final[0:2] - objects[0, 0:2])), 4),
        "object_lateral_drift_m": round(float(final[1]), 4),
        "object_rotation_deg": round(float(np.degrees(final[2])), 3),
        "distance_to_goal_m": round(float(np.linalg.norm(final[0:2] - np.array(DEMO_GOAL))), 4),
        "in_contact_at_end": bool(world.state.in_contact),
        "real_time_factor": round(seconds / wall, 1),
        "outputs": str(out),
    }
    _atomic_write_bytes(out / "metrics.json", json.dumps(metrics, indent=2).encode())
    return metrics
