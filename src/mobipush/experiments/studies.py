"""Resumable optuna studies for the project's searches (``benchmarks/tune_sac.py``, ``benchmarks/search_adaptive.py``).

A study lives in one SQLite file. A running trial beats a heartbeat every ``heartbeat_s`` seconds; a trial whose
heartbeat has been silent for three beats belonged to a search that was killed (a session's end, Ctrl-C, a lost
machine) and is marked ``FAIL`` when a search opens the study, so it neither blocks nor counts. Several searches
(processes) may share one study: each passes its own ``worker`` number and draws from its own sampler seed, and
all stop once the study holds ``total`` counted trials (a search then finishes only the trial it has in flight).

    study = open_study(folder / "study.db", "sac", "maximize", seed=0, worker=0)
    run_until(study, objective, total=8, after_trial=write_summary)
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path

import optuna
from optuna.study import MaxTrialsCallback
from optuna.trial import TrialState

#: trials that count towards a search's total: finished by their objective or stopped early by the pruner
COUNTED: tuple[TrialState, ...] = (TrialState.COMPLETE, TrialState.PRUNED)
#: sampler seeds of two workers sharing a study are this far apart (so they do not draw the same settings)
WORKER_SEED_STRIDE = 1000


def open_study(path: Path, name: str, direction: str, *, seed: int, worker: int = 0,
               pruner: optuna.pruners.BasePruner | None = None, heartbeat_s: int = 60) -> optuna.Study:
    """Create or load the study ``name`` stored in the SQLite file ``path``; fail the trials of killed searches.

    The sampler (TPE) is seeded with ``seed + WORKER_SEED_STRIDE * worker + len(study.trials)``: a resumed search
    does not replay the draws of the trials already run, and two workers started together draw differently.
    """
    if worker < 0 or heartbeat_s < 1:
        raise ValueError(f"open_study: worker must be >= 0 and heartbeat_s >= 1 (got {worker}, {heartbeat_s})")
    with warnings.catch_warnings():  # the heartbeat API is marked experimental since optuna 2.9; pinned here
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        storage = optuna.storages.RDBStorage(f"sqlite:///{path}", heartbeat_interval=int(heartbeat_s),
                                             grace_period=3 * int(heartbeat_s),
                                             engine_kwargs={"connect_args": {"timeout": 60}})
        study = optuna.create_study(study_name=name, storage=storage, direction=direction, load_if_exists=True,
                                    pruner=pruner)
        optuna.storages.fail_stale_trials(study)
    study.sampler = optuna.samplers.TPESampler(seed=seed + WORKER_SEED_STRIDE * worker + len(study.trials))
    return study


def counted_trials(study: optuna.Study) -> int:
    """How many of the study's trials count towards a search's total (:data:`COUNTED`)."""
    return len(study.get_trials(deepcopy=False, states=COUNTED))


def run_until(study: optuna.Study, objective: Callable[[optuna.Trial], float], total: int,
              after_trial: Callable[[optuna.Study], None] | None = None, **optimize) -> None:
    """Run trials until the study holds ``total`` counted ones (shared with any other worker on the study).

    ``after_trial(study)`` runs after each trial of this search ends (a summary written then survives a kill).
    An exception in the objective stops the search (``catch=()``); that trial is marked ``FAIL``.
    """
    remaining = total - counted_trials(study)
    if remaining <= 0:
        return
    callbacks = [MaxTrialsCallback(total, states=COUNTED)]
    if after_trial is not None:
        callbacks.append(lambda study, trial: after_trial(study))
    study.optimize(objective, n_trials=remaining, catch=(), callbacks=callbacks, **optimize)
