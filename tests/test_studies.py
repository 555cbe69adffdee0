"""mobipush.experiments.studies: resumable optuna studies shared by the searches of benchmarks/."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import optuna
import pytest

from mobipush.experiments.studies import counted_trials, open_study, run_until

optuna.logging.set_verbosity(optuna.logging.WARNING)


def quadratic(trial: optuna.Trial) -> float:
    x = trial.suggest_float("x", -1.0, 1.0)
    return (x - 0.25) ** 2


def test_a_resumed_study_keeps_its_trials_and_draws_anew(tmp_path):
    db = tmp_path / "study.db"
    run_until(open_study(db, "q", "minimize", seed=0), quadratic, 2)
    first = open_study(db, "q", "minimize", seed=0)
    assert counted_trials(first) == 2
    run_until(first, quadratic, 3)  # one more, not three
    again = open_study(db, "q", "minimize", seed=0)
    xs = [t.params["x"] for t in again.trials]
    assert len(xs) == 3 and xs[2] not in xs[:2]  # a sampler restarted at the same seed would replay trial 0
    run_until(again, quadratic, 3)  # nothing left to do
    assert len(open_study(db, "q", "minimize", seed=0).trials) == 3


@pytest.mark.filterwarnings("ignore:Heartbeat of storage")
def test_two_workers_draw_different_settings(tmp_path):
    db = tmp_path / "study.db"
    zero = open_study(db, "q", "minimize", seed=0, worker=0).ask().params
    one = open_study(db, "q", "minimize", seed=0, worker=1)
    trial = one.ask()
    assert quadratic(trial) >= 0.0 and trial.params != zero
    with pytest.raises(ValueError, match="worker"):
        open_study(db, "q", "minimize", seed=0, worker=-1)


def test_a_killed_searchs_trial_is_failed_on_resume_and_not_counted(tmp_path):
    """A search killed with SIGKILL mid-trial leaves a RUNNING trial; once its heartbeat is silent it is failed."""
    db = tmp_path / "study.db"
    run_until(open_study(db, "q", "minimize", seed=0), quadratic, 1)
    script = textwrap.dedent(f"""
        import time
        from mobipush.experiments.studies import open_study, run_until
        study = open_study({str(db)!r}, "q", "minimize", seed=0, heartbeat_s=2)
        run_until(study, lambda trial: time.sleep(600) or 0.0, 2)
    """)
    search = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            study = optuna.load_study(study_name="q", storage=f"sqlite:///{db}")
            if any(t.state == optuna.trial.TrialState.RUNNING for t in study.trials):
                break
            time.sleep(0.5)
        else:
            pytest.fail("the search never started its trial")
        time.sleep(3.0)  # a heartbeat or two
    finally:
        os.killpg(search.pid, signal.SIGKILL)
        search.wait()
    # grace 3 beats = 6 s; SQLite's clock (optuna's heartbeats) has whole seconds, so the checks keep 2 s from it
    fresh = open_study(db, "q", "minimize", seed=0, heartbeat_s=2)
    assert [t.state.name for t in fresh.trials] == ["COMPLETE", "RUNNING"]  # still within its grace period
    time.sleep(8.0)
    resumed = open_study(db, "q", "minimize", seed=0, heartbeat_s=2)
    assert [t.state.name for t in resumed.trials] == ["COMPLETE", "FAIL"] and counted_trials(resumed) == 1
    run_until(resumed, quadratic, 2)
    assert [t.state.name for t in resumed.trials] == ["COMPLETE", "FAIL", "COMPLETE"]


def test_after_trial_runs_after_each_trial_even_when_a_later_one_fails(tmp_path):
    study = open_study(tmp_path / "study.db", "q", "minimize", seed=0)
    seen = []

    def second_one_dies(trial: optuna.Trial) -> float:
        if trial.number == 1:
            raise RuntimeError("the search is killed")
        return quadratic(trial)

    with pytest.raises(RuntimeError, match="killed"):
        run_until(study, second_one_dies, 3, after_trial=lambda s: seen.append(counted_trials(s)))
    # the summary after trial 0 was written before the failure; the failed trial is not counted
    assert seen[0] == 1 and counted_trials(study) == 1
    assert [t.state.name for t in study.trials] == ["COMPLETE", "FAIL"]
