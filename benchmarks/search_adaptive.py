"""A joint optuna search over the adaptive pushing controller's settings for the thesis's Krivic row of Table 5.2
(issue 16: the baseline at full strength), on tuning seeds away from the suites' 10000 on.

Each trial runs the adaptive controller with one set of settings on every goal x tuning seed under the episode
protocol (the shared stop), in worker processes, and scores how far it is from the thesis's row: per goal,
the relative excess of the mean accuracy (over successful episodes) over the thesis's, the same for the
time, and twice the failure rate; summed over the goals. A score of 0 meets the row at every goal. The study
lives in ``OUT/study.db`` (SQLite, :mod:`mobipush.experiments.studies`), so an interrupted search continues
(the trial it had in flight is failed and not counted); ``OUT/search.json`` lists every trial with its per-goal
figures and the best.

    python benchmarks/search_adaptive.py --out runs/adaptive-search --trials 40 --seeds 3000-3012 --workers 2

The searched settings (all of :class:`mobipush.control.adaptive.AdaptiveConfig` that shape the push): the
push speed, the gains K_gamma, K_mu, K_omega, the running-mean window, the slow-down radius and slowest
speed, the feedback bound, the yaw-rate damping, the contact feedback (0 = Krivic et al.'s controller), the
success tolerance and the von Mises prior (kappa0, weight). Trial 0 is the hand-tuned controller that was
shipped before the search (``mobipush.control.adaptive.HAND_TUNED``); the shipped defaults are trial 62 of the
80-trial run in ``results/adaptive-search/``, to three significant digits.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

THESIS_KRIVIC = {  # Table 5.2, Krivic et al.: goal -> (success, accuracy [m], time [s])
    (3.0, 0.0): (1.0, 0.11, 8.3), (2.0, 1.0): (0.90, 0.22, 9.7), (4.0, 2.0): (0.97, 0.08, 16.4),
    (5.5, 2.0): (1.0, 0.11, 20.1), (3.0, -1.0): (1.0, 0.31, 11.8), (3.0, -1.5): (1.0, 0.13, 14.1),
}
DEFAULTS = {  # trial 0: HAND_TUNED in the search's terms
    "push_speed": 0.5, "k_gamma": 0.6, "k_mu": 0.2, "k_omega": 1.0, "gamma_window": 10, "slow_radius": 0.5,
    "min_speed_fraction": 0.15, "max_feedback": 0.4, "k_spin": 2.0, "k_contact": 0.0,
    "success_tolerance_deg": 10.0, "kappa0": 1.0, "strength": 20.0,
}


def suggest(trial) -> dict:
    """One trial's settings (keys of :data:`DEFAULTS`)."""
    return {
        "push_speed": trial.suggest_float("push_speed", 0.25, 0.5),
        "k_gamma": trial.suggest_float("k_gamma", 0.2, 1.5, log=True),
        "k_mu": trial.suggest_float("k_mu", 0.0, 0.8),
        "k_omega": trial.suggest_float("k_omega", 0.5, 2.5),
        "gamma_window": trial.suggest_int("gamma_window", 3, 20),
        "slow_radius": trial.suggest_float("slow_radius", 0.2, 1.5),
        "min_speed_fraction": trial.suggest_float("min_speed_fraction", 0.05, 0.5),
        "max_feedback": trial.suggest_float("max_feedback", 0.2, 0.8),
        "k_spin": trial.suggest_float("k_spin", 0.5, 4.0),
        "k_contact": trial.suggest_float("k_contact", 0.0, 5.0),
        "success_tolerance_deg": trial.suggest_float("success_tolerance_deg", 5.0, 20.0),
        "kappa0": trial.suggest_float("kappa0", 0.3, 5.0, log=True),
        "strength": trial.suggest_float("strength", 2.0, 60.0, log=True),
    }


def adaptive_options(settings: dict) -> dict:
    """The AdaptiveConfig keyword arguments of a trial's settings."""
    from mobipush.control.adaptive import VonMisesPrior

    options = {k: v for k, v in settings.items() if k not in ("success_tolerance_deg", "kappa0", "strength")}
    options["success_tolerance"] = math.radians(settings["success_tolerance_deg"])
    options["prior"] = VonMisesPrior(kappa0=settings["kappa0"], strength=settings["strength"])
    return options


def goal_figures(records: list[dict]) -> dict[tuple[float, float], dict]:
    """Per goal: success rate, and mean accuracy and time over the successful episodes (NaN if none)."""
    out = {}
    for goal in sorted({tuple(r["goal"]) for r in records}):
        rows = [r for r in records if tuple(r["goal"]) == goal]
        ok = [r for r in rows if r["success"]]
        out[goal] = {"success": float(np.mean([r["success"] for r in rows])),
                     "accuracy": float(np.mean([r["accuracy"] for r in ok])) if ok else math.nan,
                     "time": float(np.mean([r["time"] for r in ok])) if ok else math.nan}
    return out


def distance_to_row(figures: dict[tuple[float, float], dict]) -> float:
    """The score: summed over goals, relative accuracy and time excess over the thesis's row plus twice the
    success rate's shortfall below it (a goal with no success counts 2 for accuracy and time each)."""
    total = 0.0
    for goal, f in figures.items():
        success, accuracy, seconds = THESIS_KRIVIC[goal]
        total += 2.0 * max(0.0, success - f["success"])
        total += 2.0 if math.isnan(f["accuracy"]) else max(0.0, f["accuracy"] - accuracy) / accuracy
        total += 2.0 if math.isnan(f["time"]) else max(0.0, f["time"] - seconds) / seconds
    return total


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--trials", type=int, default=40, help="trials in all (finished ones count)")
    parser.add_argument("--seeds", default="3000-3012", help="half-open range A-B of tuning seeds")
    parser.add_argument("--goals", default="all", help="'all' (the six of Table 5.2) or '3,0;4,2'")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampler")
    args = parser.parse_args(argv)

    from mobipush.core.io import atomic_write_bytes
    from mobipush.experiments.studies import open_study, run_until
    from mobipush.experiments.tuning import run_tuning, tuning_suite

    goals = list(THESIS_KRIVIC) if args.goals == "all" else [tuple(map(float, g.split(","))) for g in
                                                            args.goals.split(";")]
    first, last = map(int, args.seeds.split("-"))
    args.out.mkdir(parents=True, exist_ok=True)
    study = open_study(args.out / "study.db", "adaptive", "minimize", seed=args.seed)
    if not study.trials:
        study.enqueue_trial(DEFAULTS)

    def objective(trial) -> float:
        options = adaptive_options(suggest(trial))
        overrides = {"adaptive": {**options, "prior": asdict(options["prior"])}}  # as a suite's options table
        started = time.monotonic()
        suite = tuning_suite("adaptive", overrides, range(first, last), goals)
        records = [asdict(case) for case in run_tuning(suite, args.workers)]
        figures = goal_figures(records)
        trial.set_user_attr("figures", {str(list(g)): f for g, f in figures.items()})
        trial.set_user_attr("seconds", round(time.monotonic() - started, 1))
        return distance_to_row(figures)

    def summarize(study) -> dict:
        """search.json: every trial so far and the best, rewritten after each trial and at the end."""
        rows = [{"number": t.number, "state": t.state.name, "score": t.value, "settings": t.params,
                 "figures": t.user_attrs.get("figures"), "seconds": t.user_attrs.get("seconds")} for t in study.trials]
        finished = [t for t in study.trials if t.state.name == "COMPLETE"]
        best = min(finished, key=lambda t: t.value) if finished else None
        summary = {"command": "python benchmarks/search_adaptive.py " + " ".join(argv or []), "seeds": args.seeds,
                   "thesis_krivic": {str(list(g)): v for g, v in THESIS_KRIVIC.items()}, "trials": rows,
                   "best": None if best is None else {"number": best.number, "score": best.value, "settings": best.params,
                                                      "figures": best.user_attrs.get("figures")}}
        atomic_write_bytes(args.out / "search.json", json.dumps(summary, indent=2).encode())
        return summary

    run_until(study, objective, args.trials, after_trial=summarize, show_progress_bar=True)
    summary = summarize(study)
    rows = summary["trials"]
    for row in rows:
        print(row["number"], row["state"], row["score"])
    print("best:", json.dumps(summary["best"], indent=1))
    return summary


if __name__ == "__main__":
    import sys

    from mobipush.core.parallel import interrupt_on_sigterm

    interrupt_on_sigterm()  # here, not in main(): a caller's (a test's) signal handlers are left alone
    try:
        main(sys.argv[1:])
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the workers are stopped; finished trials stay in study.db
        raise SystemExit("search_adaptive: interrupted; the finished trials are kept, rerun to continue") from None
