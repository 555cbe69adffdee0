"""Tuning-seed check of eq 4.13's half width for a flat plate (the robot's width / 2 against the plate's / 2):
the MPPI with a model learned for ROBOT on the six thesis goals, tuning seeds 1000-1001.

    python benchmarks/flat_bumper_half_width.py ROBOT MODEL_DIR HALF_WIDTH
"""
import sys, json
import numpy as np
from mobipush.registry import make_controller
from mobipush.experiments import run_episode
from mobipush.world import Scenario
from mobipush.core import EpisodeProtocol

robot, model, half = sys.argv[1], sys.argv[2], float(sys.argv[3])
goals = [(3, 0), (2, 1), (4, 2), (5.5, 2), (3, -1), (3, -1.5)]
out = []
ctrl = make_controller("mppi", robot=robot, model=model, options={"weights": {"bumper_half_width": half}})
for seed in (1000, 1001):
    for g in goals:
        r = run_episode(ctrl, g, seed, Scenario(obj="box", robot=robot), EpisodeProtocol(), name="mppi")
        out.append((r.success, r.accuracy, r.stop_reason))
print(robot, half, "success", np.mean([o[0] for o in out]), "acc", round(float(np.mean([o[1] for o in out if o[0]] or [np.nan])), 3),
      [o[2] for o in out])
