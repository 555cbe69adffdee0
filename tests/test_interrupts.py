"""Ctrl-C on every long command: it stops within seconds, keeps what was finished, leaves no half-written
file, exits 130, and a rerun carries on. SIGINT goes to the whole process group, as a terminal sends it."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mobipush.data import Dataset

STOP_WITHIN = 30.0
"""Seconds allowed from SIGINT to exit in a test (about 1 s measured quiet; 5 s is the promise, and CI is
a loaded machine)."""


def _default_sigint() -> None:
    # a CI job started in the background of a shell without job control inherits SIGINT ignored; a user at a
    # terminal does not: give the command the terminal's default
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(*args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mobipush.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=_default_sigint)


def wait_for(condition, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"finished before the interrupt: {proc.communicate()}"
        assert time.monotonic() < deadline, "the condition to interrupt at never came"
        time.sleep(0.05)


def interrupt(proc: subprocess.Popen) -> tuple[float, str]:
    """SIGINT to the process group; returns seconds until exit and stderr."""
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    elapsed = time.monotonic() - sent
    assert proc.returncode == 130, err
    assert elapsed < STOP_WITHIN, f"took {elapsed:.1f} s to stop"
    assert "Traceback" not in err and "interrupted" in err
    print(f"{proc.args[3]}: exit 130 {elapsed:.2f} s after SIGINT")  # shown with pytest -s
    return elapsed, err


def no_temporary_files(folder: Path) -> bool:
    return not [p for p in folder.rglob("*") if p.name.endswith(".tmp") or p.name.endswith(".old")]


def test_collect_with_two_workers_stops_keeps_shards_and_resumes(tmp_path):
    out = tmp_path / "ds"
    args = ("collect", "--out", str(out), "--episodes", "80", "--seed", "4", "--workers", "2")
    proc = start(*args)
    wait_for(lambda: len(list((out / "shards").glob("episode-*.parquet"))) >= 2, proc)
    interrupt(proc)
    assert no_temporary_files(out)
    manifest = json.loads((out / "manifest.json").read_text())
    assert not manifest["complete"] and 0 < manifest["episodes"] < 80
    kept = {s["file"] for s in manifest["shards"]}
    resumed = subprocess.run([sys.executable, "-m", "mobipush.cli", *args, "--resume", "--json"], capture_output=True,
                             text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    dataset = Dataset.open(out)
    assert dataset.manifest["complete"] and len(dataset.episodes) == 80
    assert kept <= {s["file"] for s in dataset.manifest["shards"]}


def test_bench_stops_keeps_records_and_a_rerun_finishes(tmp_path):
    out = tmp_path / "suite"
    args = ("bench", "--suite", "free", "--controllers", "adaptive", "--seeds", "4", "--goals", "3,0 2,1",
            "--workers", "2", "--out", str(out), "--no-figures")
    proc = start(*args)
    wait_for(lambda: len(list((out / "episodes").glob("*.json"))) >= 1, proc)
    interrupt(proc)
    assert no_temporary_files(out)
    kept = sorted((out / "episodes").glob("*.json"))
    assert 1 <= len(kept) < 8 and all(json.loads(f.read_text())["controller"] == "adaptive" for f in kept)
    rerun = subprocess.run([sys.executable, "-m", "mobipush.cli", *args, "--json"], capture_output=True, text=True,
                           timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert len(list((out / "episodes").glob("*.json"))) == 8


def test_train_keeps_the_best_weights(tiny_data, tmp_path):
    out = tmp_path / "model"
    proc = start("train", "--data", str(tiny_data), "--out", str(out), "--epochs", "100000", "--patience", "100000")
    time.sleep(12)  # data loaded, some epochs done
    interrupt(proc)
    config = json.loads((out / "config.json").read_text())
    assert config["metadata"]["interrupted"] and (out / "weights.safetensors").is_file()
    assert no_temporary_files(tmp_path)
    from mobipush.models import load

    assert load(out).kind == "ensemble"


def test_compare_models_and_tune_keep_only_finished_work(tiny_data, tmp_path):
    out = tmp_path / "cmp"
    proc = start("compare-models", "--data", str(tiny_data), "--out", str(out), "--archs", "analytical,det-mlp",
                 "--epochs", "100000", "--patience", "100000")
    wait_for(lambda: (out / "analytical.json").is_file(), proc)
    time.sleep(2)
    interrupt(proc)
    assert not (out / "det-mlp.json").exists() and no_temporary_files(out)  # the unfinished one is not a result
    tune = tmp_path / "tune"
    proc = start("tune", "--data", str(tiny_data), "--out", str(tune), "--epochs", "100000", "--patience", "100000")
    time.sleep(12)
    interrupt(proc)
    log = tune / "trials.jsonl"
    assert not log.exists() or log.read_text() == ""  # the interrupted trial is not logged as finished


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_train_sac_saves_a_checkpoint_that_resumes(tmp_path):
    out = tmp_path / "sac"
    args = ("train-sac", "--out", str(out), "--timesteps", "200000", "--eval-freq", "100000", "--checkpoint-freq",
            "100000")
    proc = start(*args)
    time.sleep(15)  # learning
    interrupt(proc)
    state = json.loads((out / "checkpoint" / "state.json").read_text())
    assert state["timesteps"] > 0 and (out / "checkpoint" / "model.zip").is_file() and no_temporary_files(out)


def assert_gone_soon(pids: list[int]) -> None:
    """Every process of ``pids`` exits within :data:`STOP_WITHIN` seconds."""
    deadline = time.monotonic() + STOP_WITHIN
    while any(Path(f"/proc/{pid}").exists() for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(Path(f"/proc/{pid}").exists() for pid in pids), "workers outlived the parent"


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    children = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            children.append(int(stat.parent.name))
    return children


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")
def test_sigterm_to_the_parent_alone_stops_its_workers_and_keeps_records(tmp_path):
    """`kill PID` (or pkill) reaches only the parent: it must stop its worker processes too, not orphan them."""
    out = tmp_path / "suite"
    proc = start("bench", "--suite", "free", "--controllers", "adaptive", "--seeds", "4", "--goals", "3,0 2,1",
                 "--workers", "2", "--out", str(out), "--no-figures")
    wait_for(lambda: len(list((out / "episodes").glob("*.json"))) >= 1, proc)
    workers = _children(proc.pid)
    assert workers, "the bench runs in worker processes"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err, err
    assert_gone_soon(workers)
    assert no_temporary_files(out) and list((out / "episodes").glob("*.json"))


def test_sigterm_to_tune_controller_stops_its_workers():
    """mobipush tune-controller (and benchmarks/search_adaptive.py, which runs its cases) run episodes in worker
    processes: SIGTERM to the parent alone must stop them, not leave them to finish every queued case."""
    proc = subprocess.Popen([sys.executable, "-m", "mobipush.cli", "tune-controller", "--controller", "adaptive",
                             "--goals", "3,0", "--seeds", "3000-3040", "--workers", "2", "--log", os.devnull],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    wait_for(lambda: len(_children(proc.pid)) >= 2, proc)
    time.sleep(3.0)  # the workers have started episodes
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err, err
    assert_gone_soon(workers)


def test_an_interrupt_raised_inside_exec_source_still_exits_130(tmp_path):
    """CPython records a KeyboardInterrupt that leaves ``exec`` of source text (dataclasses and namedtuples are
    built that way while modules import), caught or not, and ``python -m`` then dies by SIGINT at exit: CI once
    saw -2 instead of 130. Run as ``-m``, the way the tests above start commands."""
    (tmp_path / "probe.py").write_text(
        "import mobipush.cli as cli\n"
        "from mobipush.cli.common import on_interrupt\n"
        "def app():\n"
        "    with on_interrupt('nothing kept'):\n"
        "        exec('raise KeyboardInterrupt')\n"
        "cli.app = app\n"
        "cli.main()\n")
    proc = subprocess.run([sys.executable, "-m", "probe"], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path, preexec_fn=_default_sigint)
    assert proc.returncode == 130, proc.stderr
    assert "interrupted: nothing kept" in proc.stderr
