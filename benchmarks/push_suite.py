"""Run the pushing controller on goals x seeds under the episode protocol and write one CSV row per episode.

    python benchmarks/push_suite.py --seeds 30 --samples 256 --out results/mppi-free.csv [--workers 2]

Used to tune and to check the controller; ``mobipush bench`` (the experiments suite) supersedes it.
"""

from __future__ import annotations

import argparse
import csv
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

THESIS_GOALS = ((3.0, 0.0), (2.0, 1.0), (4.0, 2.0), (5.5, 2.0), (3.0, -1.0), (3.0, -1.5))
FIELDS = ("goal_x", "goal_y", "seed", "success", "accuracy", "time", "path_length_object", "path_length_robot",
          "stop_reason", "samples")


def _run(goal, seed, samples):
    import torch

    torch.set_num_threads(1)
    from mobipush.experiments import run_episode
    from mobipush.experiments.controllers import make_controller

    r = run_episode(make_controller("mppi", samples=samples, seed=seed), goal, seed, name="mppi")
    return {"goal_x": goal[0], "goal_y": goal[1], "seed": seed, "success": int(r.success),
            "accuracy": round(r.accuracy, 4), "time": round(r.time, 2),
            "path_length_object": round(r.path_length_object, 3), "path_length_robot": round(r.path_length_robot, 3),
            "stop_reason": r.stop_reason, "samples": samples}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    done = set()
    if args.out.is_file():
        with open(args.out) as f:
            done = {(float(r["goal_x"]), float(r["goal_y"]), int(r["seed"])) for r in csv.DictReader(f)}
    todo = [(g, s) for g in THESIS_GOALS for s in range(args.seeds) if (g[0], g[1], s) not in done]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    new = not args.out.is_file()
    with open(args.out, "a", newline="") as f, ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        writer = csv.DictWriter(f, FIELDS)
        if new:
            writer.writeheader()
        for fut in as_completed([pool.submit(_run, g, s, args.samples) for g, s in todo]):
            writer.writerow(fut.result())
            f.flush()


if __name__ == "__main__":
    main()
