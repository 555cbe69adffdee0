"""Start and stop a ROS 1 graph from Python: ``roscore`` on a free port, ``roslaunch`` of the package's launch
files, every process stopped by its PID (process group) however the caller ends.

``mobipush ros-sim`` and the end-to-end tests use :class:`RosStack`; it needs the Debian ROS packages
(``roscore``, ``roslaunch`` on PATH) but imports no ROS module itself.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import xmlrpc.client
from importlib.resources import files
from pathlib import Path

from mobipush.errors import InputError
from mobipush.ros.processes import ProcessGroup, import_problem, terminate
from mobipush.ros.processes import descendants as descendants  # re-exported for the tests and benchmarks


class RosUnavailable(InputError):
    """ROS 1 is not installed (or not reachable from this Python); the message says how to get it."""


ROS_HINT = ("install ROS 1 from Debian's packages and let the virtual environment see them: "
            "scripts/setup-ros.sh (README, 'On the robot')")


ROS1_DIST = Path("/usr/lib/python3/dist-packages")
"""Where Debian's ROS 1 Python packages are."""

SHARED_PACKAGES = ("std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "rosgraph_msgs", "diagnostic_msgs",
                   "visualization_msgs", "actionlib_msgs")
"""Message packages both ROS versions name alike: in one environment with the ros2 extra, ROS 2's would win."""


def ros1_python_path() -> str:
    """A folder of links to Debian's ROS 1 message packages that share a name with ROS 2's: first on a ROS 1
    process's ``PYTHONPATH``, it gives rospy its own messages in an environment that also has ROS 2's (made
    on first use, inside the environment, ``sys.prefix``)."""
    folder = Path(sys.prefix) / "mobipush-ros1-python"
    folder.mkdir(exist_ok=True)
    for name in SHARED_PACKAGES:
        link, target = folder / name, ROS1_DIST / name
        if target.is_dir() and not link.exists():
            try:
                link.symlink_to(target, target_is_directory=True)
            except FileExistsError:  # another process made it first
                pass
    return str(folder)


def ros1_environment(env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: this process's) with :func:`ros1_python_path` first on ``PYTHONPATH``."""
    env = dict(os.environ if env is None else env)
    env["PYTHONPATH"] = os.pathsep.join([ros1_python_path()] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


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
    problem = import_problem(sys.executable, "import rospy, rosbag, geometry_msgs.msg, genpy; "
                             "assert issubclass(geometry_msgs.msg.Twist, genpy.Message)", ros1_environment())
    return None if problem is None else f"rospy is not importable from {sys.executable} ({problem}); {ROS_HINT}"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class RosStack(ProcessGroup):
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
        super().__init__(self.log_dir, self._environment())
        self.core: subprocess.Popen | None = None

    def _environment(self) -> dict[str, str]:
        env = ros1_environment()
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

    def launch(self, name: str, **args) -> subprocess.Popen:
        """``roslaunch`` a launch file of the package with ``arg:=value`` arguments."""
        argv = ["roslaunch", "--wait", str(launch_file(name))] + [f"{k}:={v}" for k, v in args.items()]
        return self.spawn(argv, Path(name).stem)

    def node(self, module: str, name: str, *remaps: str, **params) -> subprocess.Popen:
        """Run one node (``python -m mobipush.ros.ros1 MODULE``) with private parameters."""
        argv = [sys.executable, "-m", "mobipush.ros.ros1", module, f"__name:={name}", *remaps]
        argv += [f"_{k}:={v}" for k, v in params.items()]
        return self.spawn(argv, name)

    @staticmethod
    def terminate(proc: subprocess.Popen, grace: float = 10.0) -> None:
        """SIGINT the process group (ROS's clean shutdown), then SIGKILL what is left after ``grace`` seconds."""
        terminate(proc, grace)

    def stop(self) -> None:
        """Stop every process started here, launched ones first and roscore last."""
        for proc in reversed(self.processes):
            self.terminate(proc)
        self.processes.clear()

