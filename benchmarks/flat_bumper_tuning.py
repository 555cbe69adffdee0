"""Tuning-seed check of the pushing cost for a robot with a flat plate: the MPPI with a model learned for ROBOT on
the six thesis goals, tuning seeds 1000-1001 by default (never the development or evaluation blocks,
mobipush.core.seeds), with cost
weights over the registry's for that robot.

    python benchmarks/flat_bumper_tuning.py ROBOT MODEL_DIR [--weight bumper_half_width=0.165] [--weight c_centre=5]

Prints success, mean accuracy of the successful pushes and each push's stop reason, and with ``--out`` writes
them as JSON with the command, settings and commit.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from mobipush.core import EpisodeProtocol
from mobipush.core.seeds import refuse_for_tuning
from mobipush.errors import InputError
from mobipush.experiments import run_episode
from mobipush.experiments.provenance import current_provenance
from mobipush.registry import make_controller
from mobipush.world import Scenario

GOALS = ((3.0, 0.0), (2.0, 1.0), (4.0, 2.0), (5.5, 2.0), (3.0, -1.0), (3.0, -1.5))
TUNING_SEEDS = (1000, 1001)


def weight(text: str) -> tuple[str, float]:
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"--weight {text!r}: KEY=VALUE")
    return key, float(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("robot")
    parser.add_argument("model")
    parser.add_argument("--weight", type=weight, action="append", default=[], help="a PushCostWeights field")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(TUNING_SEEDS))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    try:
        refuse_for_tuning(args.seeds, "flat_bumper_tuning")
    except InputError as exc:
        parser.error(str(exc))
    torch.set_num_threads(1)  # as the suite runner: an MPPI episode's outcome depends on the thread count
    weights = dict(args.weight)
    controller = make_controller("mppi", robot=args.robot, model=args.model, options={"weights": weights})
    outcomes = [run_episode(controller, goal, seed, Scenario(obj="box", robot=args.robot), EpisodeProtocol(),
                            name="mppi") for seed in args.seeds for goal in GOALS]
    succeeded = [r.accuracy for r in outcomes if r.success]
    summary = {"robot": args.robot, "weights": weights, "seeds": args.seeds,
               "success": float(np.mean([r.success for r in outcomes])),
               "accuracy": float(np.mean(succeeded)) if succeeded else None,
               "episodes": [{"goal": list(r.goal), "seed": r.seed, "success": r.success, "accuracy": r.accuracy,
                             "stop_reason": r.stop_reason, "time": r.time} for r in outcomes]}
    print(f"{args.robot} {weights}: success {summary['success']:.3f}, accuracy {summary['accuracy']} m, "
          f"stops {[r.stop_reason for r in outcomes]}")
    if args.out:
        record = {"command": " ".join(["python", *sys.argv]), "provenance": current_provenance(), **summary}
        args.out.write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
