"""A small optuna search over SAC's hyperparameters for the pushing baseline (issue 16: the baseline at full
strength), on the training goals of ``mobipush train-sac``.

Each trial trains a policy for ``--steps`` environment steps with the trial's settings into
``OUT/trial-<n>/`` (a ``mobipush train-sac`` folder) and scores it by the mean evaluation reward of its last
``--score-last`` evaluations (the plateau, not one lucky evaluation). Trials report each evaluation to optuna,
whose median pruner stops a trial that trails the median of the finished ones. The study lives in
``OUT/study.db`` (SQLite, :mod:`mobipush.experiments.studies`): an interrupted search keeps its finished trials
and a rerun continues it; the trial that was in flight is marked failed (``FAIL`` in ``search.json``) once its
heartbeat has been silent for three ``--heartbeat`` periods, and does not count towards ``--trials``. Two searches
with different ``--worker`` numbers share one folder, one core each.
``OUT/search.json`` lists every trial (settings, score, state, seconds) and the best one.

    python benchmarks/tune_sac.py --out runs/sac-search --trials 8 --steps 150000
    python benchmarks/tune_sac.py --out runs/sac-search --trials 8 --steps 150000 --worker 1   # a second core
    mobipush train-sac --out DIR --timesteps 1000000 --hyper learning_rate=... --hyper ...   # the best, to 1M

The search space: learning rate (log, 1e-4 .. 3e-3), batch size (128, 256, 512), discount (0.98, 0.99,
0.995), target update tau (0.005, 0.01, 0.02), network width (128, 256, 400) and the update ratio
(train_freq / gradient_steps: 1/1, the default, or 2/1: one gradient step per two environment steps,
half the compute).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def suggest(trial) -> dict:
    """One trial's hyperparameters (names of :data:`mobipush.envs.sac_training.SAC_HYPERPARAMETERS`)."""
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [128, 256, 512]),
        "gamma": trial.suggest_categorical("gamma", [0.98, 0.99, 0.995]),
        "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
        "width": trial.suggest_categorical("width", [128, 256, 400]),
        "train_freq": trial.suggest_categorical("train_freq", [1, 2]),
    }


def score(log: dict, last: int) -> float:
    """Mean evaluation reward over the last ``last`` evaluations of a learning curve."""
    rewards = np.asarray(log["results"], dtype=float).mean(axis=1)
    return float(rewards[-last:].mean()) if len(rewards) else float("-inf")


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="search folder (study.db, trial-<n>/, search.json)")
    parser.add_argument("--trials", type=int, default=8, help="trials in all (finished ones count)")
    parser.add_argument("--steps", type=int, default=150_000, help="environment steps per trial")
    parser.add_argument("--eval-freq", type=int, default=10_000)
    parser.add_argument("--eval-episodes", type=int, default=12)
    parser.add_argument("--score-last", type=int, default=3, help="evaluations averaged for the score")
    parser.add_argument("--max-steps", type=int, default=None, help="episode length (default: train-sac's)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampler and of every trial's training")
    parser.add_argument("--worker", type=int, default=0, help="this search's number among those sharing --out")
    parser.add_argument("--heartbeat", type=int, default=60, help="seconds between a running trial's heartbeats")
    args = parser.parse_args(argv)

    import optuna

    from mobipush.control.threads import use_threads
    from mobipush.core.io import atomic_write_bytes
    from mobipush.envs.sac_training import SACTrainConfig, read_learning_curve, train_sac
    from mobipush.experiments.studies import open_study, run_until

    use_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    pruner = optuna.pruners.MedianPruner(n_startup_trials=2, n_warmup_steps=args.steps // 2)
    study = open_study(args.out / "study.db", "sac", "maximize", seed=args.seed, worker=args.worker, pruner=pruner,
                       heartbeat_s=args.heartbeat)

    def objective(trial) -> float:
        hyper = suggest(trial)
        extra = {} if args.max_steps is None else {"max_steps": args.max_steps}
        config = SACTrainConfig(timesteps=args.steps, seed=args.seed, eval_freq=args.eval_freq,
                                eval_episodes=args.eval_episodes, checkpoint_freq=args.steps, hyperparameters=hyper,
                                **extra)
        folder = args.out / f"trial-{trial.number}"
        started = time.monotonic()
        reported = set()

        def progress(done: int, total: int, best: float) -> None:
            file = folder / "evaluations.npz"
            if not file.is_file():
                return
            log = read_learning_curve(file)
            for step, rewards in zip(log["timesteps"], log["results"]):
                if int(step) not in reported:
                    reported.add(int(step))
                    trial.report(float(np.mean(rewards)), int(step))
            if trial.should_prune():
                raise optuna.TrialPruned()

        train_sac(config, folder, resume=False, progress=progress)
        trial.set_user_attr("seconds", round(time.monotonic() - started, 1))
        return score(read_learning_curve(folder), args.score_last)

    def summarize(study) -> dict:
        """search.json: every trial so far and the best, rewritten after each trial and at the end."""
        rows = [{"number": t.number, "state": t.state.name, "score": t.value, "hyperparameters": t.params,
                 "seconds": t.user_attrs.get("seconds")} for t in study.trials]
        finished = [t for t in study.trials if t.state.name == "COMPLETE"]
        best = max(finished, key=lambda t: t.value) if finished else None
        summary = {"command": "python benchmarks/tune_sac.py " + " ".join(argv or []), "steps_per_trial": args.steps,
                   "trials": rows, "best": None if best is None else {"number": best.number, "score": best.value,
                                                                       "hyperparameters": best.params}}
        atomic_write_bytes(args.out / "search.json", json.dumps(summary, indent=2).encode())
        return summary

    run_until(study, objective, args.trials, after_trial=summarize)
    summary = summarize(study)
    rows = summary["trials"]
    for row in rows:
        print(row)
    print("best:", summary["best"])
    return summary


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
