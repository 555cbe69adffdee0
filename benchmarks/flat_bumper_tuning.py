"""Tuning-seed check of eq 4.13's half width for a flat plate (the robot's width / 2 against the plate's / 2):
the MPPI with a model learned for ROBOT on the six thesis goals, tuning seeds 1000-1001 (never the evaluation
block from 10000).

    python benchmarks/flat_bumper_half_width.py ROBOT MODEL_DIR HALF_WIDTH
"""

from __future__ import annotations

import argparse

import numpy as np

from mobipush.core import EpisodeProtocol
from mobipush.experiments import run_episode
from mobipush.registry import make_controller
from mobipush.world import Scenario

GOALS = ((3.0, 0.0), (2.0, 1.0), (4.0, 2.0), (5.5, 2.0), (3.0, -1.0), (3.0, -1.5))
TUNING_SEEDS = (1000, 1001)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("robot")
    parser.add_argument("model")
    parser.add_argument("half_width", type=float)
    args = parser.parse_args()
    controller = make_controller("mppi", robot=args.robot, model=args.model,
                                 options={"weights": {"bumper_half_width": args.half_width}})
    outcomes = [run_episode(controller, goal, seed, Scenario(obj="box", robot=args.robot), EpisodeProtocol(),
                            name="mppi") for seed in TUNING_SEEDS for goal in GOALS]
    succeeded = [r.accuracy for r in outcomes if r.success]
    print(f"{args.robot} half width {args.half_width:g} m: success {np.mean([r.success for r in outcomes]):.3f}, "
          f"accuracy {np.mean(succeeded) if succeeded else float('nan'):.3f} m, stops {[r.stop_reason for r in outcomes]}")


if __name__ == "__main__":
    main()
