"""Start and stop a ROS 1 graph from Python: ``roscore`` on a free port, ``roslaunch`` of the package's launch
files, every process stopped by its PID (process group) however the caller ends.

``mobipush ros-sim`` and the end-to-end tests use :class:`RosStack`; it needs the Debian ROS packages
(``roscore``, ``roslaunch`` on PATH) but imports no ROS module itself.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import xmlrpc.client
from importlib.resources import files
from pathlib import Path

from mobipush.errors import InputError


class RosUnavailable(InputError):
    """ROS 1 is not installed (or not reachable from this Python); the message says how to get it."""


ROS_HINT = ("install ROS 1 from Debian's packages and let the virtual environment see them: "
            "scripts/setup-ros.sh (README, 'On the robot')")


def package_dir() -> Path:
    """The ``mobipush_ros`` ROS package folder (launch files, parameters, node executables)."""
    return Path(str(files("mobipush.ros") / "mobipush_ros"))


def launch_file(name: str) -> Path:
    path = package_dir() / "launch" / name
    if not path.is_file():
        raise InputError(f"launch file {name} is not in {package_dir() / 'launch'}")
    return path


def ros_available() -> str | None:
    """None when ``roscore``, ``roslaunch`` and rospy are usable from here, else why not."""
    for tool in ("roscore", "roslaunch"):
        if shutil.which(tool) is None:
            return f"{tool} is not on PATH; {ROS_HINT}"
    probe = subprocess.run([sys.executable, "-c", "import rospy, rosbag"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"rospy is not importable from {sys.executable}; {ROS_HINT}"
    return None


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class RosStack:
    """A private ROS master and the processes launched against it.

    Example::

        with RosStack() as ros:
            lab = ros.launch("sim_lab.launch", goal="3,0", seed=0, out="data")
            ros.wait(lab, timeout=120)
    """

    def __init__(self, log_dir: str | Path | None = None):
        problem = ros_available()
        if problem is not None:
            raise RosUnavailable(problem)
        self.port = free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        self._own_logs = log_dir is None
        self.log_dir = Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix="mobipush-ros-"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.processes: list[subprocess.Popen] = []
        self.env = self._environment()
        self.core: subprocess.Popen | None = None

    def _environment(self) -> dict[str, str]:
        env = dict(os.environ)
        paths = [str(package_dir())] + [p for p in env.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
        env.update(ROS_MASTER_URI=self.uri, ROS_HOSTNAME="127.0.0.1", ROS_HOME=str(self.log_dir),
                   ROS_LOG_DIR=str(self.log_dir / "log"), ROS_PACKAGE_PATH=os.pathsep.join(paths),
                   PATH=os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")]),
                   PYTHONUNBUFFERED="1")
        return env

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> RosStack:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self, timeout: float = 30.0) -> None:
        """Start ``roscore`` on the free port and wait until the master answers."""
        self.core = self.spawn(["roscore", "-p", str(self.port)], "roscore")
        deadline = time.monotonic() + timeout
        master = xmlrpc.client.ServerProxy(self.uri)
        while time.monotonic() < deadline:
            if self.core.poll() is not None:
                raise RuntimeError(f"roscore exited with {self.core.returncode}; see {self.log_dir}/roscore.log")
            try:
                code, _msg, _ = master.getSystemState("/mobipush")
                if code == 1:
                    return
            except OSError:
                pass
            time.sleep(0.1)
        raise RuntimeError(f"roscore did not answer on {self.uri} within {timeout:g} s")

    def spawn(self, argv: list[str], name: str) -> subprocess.Popen:
        """Start a process in its own process group, its output in ``log_dir/NAME.log``."""
        log = open(self.log_dir / f"{name}.log", "ab")
        proc = subprocess.Popen(argv, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        log.close()
        self.processes.append(proc)
        return proc

    def launch(self, name: str, **args) -> subprocess.Popen:
        """``roslaunch`` a launch file of the package with ``arg:=value`` arguments."""
        argv = ["roslaunch", "--wait", str(launch_file(name))] + [f"{k}:={v}" for k, v in args.items()]
        return self.spawn(argv, Path(name).stem)

    def node(self, module: str, name: str, *remaps: str, **params) -> subprocess.Popen:
        """Run one node module (``python -m mobipush.ros.nodes.MODULE``) with private parameters."""
        argv = [sys.executable, "-m", f"mobipush.ros.nodes.{module}", f"__name:={name}", *remaps]
        argv += [f"_{k}:={v}" for k, v in params.items()]
        return self.spawn(argv, name)

    @staticmethod
    def wait(proc: subprocess.Popen, timeout: float) -> int | None:
        """Wait for ``proc`` to exit; its return code, or None when it is still running after ``timeout``."""
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    @staticmethod
    def terminate(proc: subprocess.Popen, grace: float = 10.0) -> None:
        """SIGINT the process group (ROS's clean shutdown), then SIGKILL what is left after ``grace`` seconds."""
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

    def stop(self) -> None:
        """Stop every process started here, launched ones first and roscore last."""
        for proc in reversed(self.processes):
            self.terminate(proc)
        self.processes.clear()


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
