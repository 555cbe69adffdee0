"""Processes of a ROS graph, started and stopped by their PIDs (ROS 1's roslaunch and the ROS 2 launcher alike)."""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

PR_SET_PDEATHSIG = 1
"""prctl(2): the signal a process gets when the thread that started it dies (Linux)."""


def die_with_parent() -> None:
    """In a child before ``exec`` (``preexec_fn``): SIGTERM it when its starter dies, so a launcher that is killed
    outright (SIGKILL, a test's timeout) leaves no node running. Linux only; elsewhere nothing."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def cpu_seconds(pid: int) -> float | None:
    """CPU time (user + system) process ``pid`` has used so far [s], from ``/proc``; None when it is gone."""
    try:
        fields = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class CpuMeter:
    """How much of one core each process used: CPU seconds sampled against the wall clock.

    Call :meth:`sample` now and then (a watch loop does); :meth:`shares` gives, per process, its CPU time over the
    middle half of the sampled span divided by that span's wall time, which leaves out the start (imports, a model
    loading) and the end (shutdown).
    """

    def __init__(self) -> None:
        self.samples: dict[str, list[tuple[float, float]]] = {}

    def sample(self, procs: dict[str, subprocess.Popen]) -> None:
        now = time.monotonic()
        for name, proc in procs.items():
            used = cpu_seconds(proc.pid) if proc.poll() is None else None
            if used is not None:
                self.samples.setdefault(name, []).append((now, used))

    def shares(self) -> dict[str, float]:
        """Per process, the share of one core it used (1.0 = a whole core) over the middle half of the span."""
        times = [t for series in self.samples.values() for t, _ in series]
        if not times:
            return {}
        first, last = min(times), max(times)
        start, end = first + 0.25 * (last - first), first + 0.75 * (last - first)
        out = {}
        for name, series in self.samples.items():
            inside = [(t, c) for t, c in series if start <= t <= end]
            if len(inside) >= 2 and inside[-1][0] > inside[0][0]:
                out[name] = (inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0])
        return out


class ProcessGroup:
    """Processes started for one ROS graph, each in its own process group, its output in ``log_dir/NAME.log``;
    :attr:`cpu` holds what the watch loops sampled of their CPU use."""

    def __init__(self, log_dir: Path, env: dict[str, str]):
        self.log_dir, self.env = log_dir, env
        self.processes: list[subprocess.Popen] = []
        self.cpu = CpuMeter()

    def spawn(self, argv: list[str], name: str) -> subprocess.Popen:
        """Start ``argv`` in a session of its own (so it can be stopped as a group), ended with this process
        (:func:`die_with_parent`)."""
        log = open(self.log_dir / f"{name}.log", "ab")
        proc = subprocess.Popen(argv, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=die_with_parent)
        log.close()
        self.processes.append(proc)
        return proc

    @staticmethod
    def wait(proc: subprocess.Popen, timeout: float) -> int | None:
        """Wait for ``proc`` to exit; its return code, or None when it still runs after ``timeout``."""
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None


def import_problem(python: str, code: str, env: dict[str, str]) -> str | None:
    """None when ``code`` (imports) runs in a child ``python`` with ``env``, else the last line of its error."""
    probe = subprocess.run([python, "-c", code], capture_output=True, text=True, env=env)
    if probe.returncode == 0:
        return None
    lines = probe.stderr.strip().splitlines()
    return lines[-1] if lines else f"exit {probe.returncode}"


def terminate(proc: subprocess.Popen, grace: float = 10.0) -> None:
    """SIGINT ``proc``'s process group (ROS's clean shutdown), then SIGKILL it and every descendant left after
    ``grace`` seconds."""
    family = descendants(proc.pid)  # roslaunch puts each node in a session of its own
    if proc.poll() is None:
        _kill_group(proc.pid, signal.SIGINT)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            pass
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and any(_alive(pid) for pid in family):
        time.sleep(0.1)
    for pid in [proc.pid, *family]:
        _kill_group(pid, signal.SIGKILL)
        _kill(pid, signal.SIGKILL)
    if proc.poll() is None:
        proc.wait(5.0)

def descendants(pid: int) -> list[int]:
    """PIDs of every living descendant of ``pid`` (from ``/proc``; empty where there is none)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, PermissionError):
        return False
    return Path(f"/proc/{pid}/stat").is_file() and " Z " not in Path(f"/proc/{pid}/stat").read_text()


def _kill(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _kill_group(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass
