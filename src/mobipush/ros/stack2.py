"""Start and stop a ROS 2 graph from Python, without ``ros2 launch``: each node of a
:class:`~mobipush.ros.launch_plan.LaunchPlan` as a process of its own (``python -m mobipush.ros.ros2 NODE
--ros-args ...``), on one DDS domain, every process stopped by its PID however the caller ends.

``mobipush ros-sim --ros 2``, ``mobipush ros-lab --ros 2`` and the ROS 2 end-to-end tests use
:class:`Ros2Stack`; it imports no ROS module itself (the ``ros2`` extra must be installed for the nodes).
"""

from __future__ import annotations

import importlib.util
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mobipush.errors import InputError
from mobipush.ros.launch_plan import LaunchPlan, NodeSpec, ros_args
from mobipush.ros.processes import ProcessGroup, import_problem, terminate
from mobipush.ros.stack import ros1_python_path

ROS2_HINT = 'install the ROS 2 Jazzy packages: pip install -e ".[ros2]" (README, "On the robot")'


class Ros2Unavailable(InputError):
    """rclpy is not importable here; the message says how to get it."""


def ros2_available() -> str | None:
    """None when rclpy and the messages are importable from this Python (checked in a child process), else why not."""
    if importlib.util.find_spec("rclpy") is None:
        return f"rclpy is not installed for {sys.executable}; {ROS2_HINT}"
    problem = import_problem(sys.executable, "import rclpy, geometry_msgs.msg, nav_msgs.msg, diagnostic_msgs.msg, "
                             "visualization_msgs.msg, lifecycle_msgs.srv, rosgraph_msgs.msg", ros2_environment())
    return None if problem is None else f"rclpy does not load ({problem}); {ROS2_HINT}"


def private_domain_id() -> int:
    """A DDS domain for a private run (ros-sim, tests): 1-101 away from the default 0, from the PID and a draw."""
    return 1 + (os.getpid() * 7 + random.randrange(1000)) % 101


def ros2_environment(domain_id: int | None = None, env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: this process's) for ROS 2 processes: without the ROS 1 message overlay, Fast DDS,
    discovery on this machine only unless the caller chose otherwise, and ``domain_id`` when given."""
    env = dict(os.environ if env is None else env)
    overlay = ros1_python_path() if Path("/usr/lib/python3/dist-packages/rospy").is_dir() else None
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and p != overlay]
    env["PYTHONPATH"] = os.pathsep.join(paths)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    if domain_id is not None:
        if not 0 <= int(domain_id) <= 232:
            raise InputError(f"ROS_DOMAIN_ID={domain_id} must be in [0, 232]")
        env["ROS_DOMAIN_ID"] = str(int(domain_id))
    return env


class Ros2Stack(ProcessGroup):
    """The processes of one ROS 2 graph.

    Args:
        domain_id: the DDS domain (None: the caller's ``ROS_DOMAIN_ID``, else ROS's default 0).
        log_dir: where each process's output goes (``NAME.log``); a temporary folder by default.

    Example::

        with Ros2Stack(domain_id=private_domain_id()) as ros:
            procs = ros.launch(sim_lab_plan(goal="3,0", exit_when_saved="true"))
            ros.wait(procs["data_saver"], timeout=120)
    """

    def __init__(self, domain_id: int | None = None, log_dir: str | Path | None = None):
        problem = ros2_available()
        if problem is not None:
            raise Ros2Unavailable(problem)
        self.log_dir = Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix="mobipush-ros2-"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        super().__init__(self.log_dir, ros2_environment(domain_id))
        self.env["ROS_LOG_DIR"] = str(self.log_dir / "ros")
        self.domain_id = int(self.env.get("ROS_DOMAIN_ID", "0"))

    def __enter__(self) -> Ros2Stack:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def node(self, spec: NodeSpec, files: tuple[Path, ...] = ()) -> subprocess.Popen:
        """Start one node of a plan."""
        argv = [sys.executable, "-m", "mobipush.ros.ros2", spec.name, *ros_args(spec, files)]
        if spec.cpus:
            argv = ["taskset", "-c", spec.cpus, *argv]
        return self.spawn(argv, spec.name)

    def launch(self, plan: LaunchPlan) -> dict[str, subprocess.Popen]:
        """Start every node of ``plan``; the processes by node name."""
        return {spec.name: self.node(spec, plan.parameter_files) for spec in plan.nodes}

    def watch(self, procs: dict[str, subprocess.Popen], until: float | None = None,
              ends_with: str | None = None) -> str | None:
        """Wait until ``ends_with``'s process exits, any process fails, or ``until`` (a ``time.monotonic``);
        the name of a process that failed, else None. Samples the processes' CPU use into :attr:`cpu`."""
        while until is None or time.monotonic() < until:
            self.cpu.sample(procs)
            for name, proc in procs.items():
                code = proc.poll()
                if code is not None and (name == ends_with or code != 0):
                    return None if code == 0 and name == ends_with else name
            time.sleep(0.1)
        return None

    def stop(self, grace: float = 4.0) -> None:
        """SIGINT every process (the nodes stop cleanly: a controller's last zero goes out), SIGKILL what is
        left after ``grace`` seconds."""
        for proc in self.processes:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGINT)
                except (ProcessLookupError, PermissionError):
                    pass
        deadline = time.monotonic() + grace
        for proc in self.processes:
            try:
                proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for proc in reversed(self.processes):
            terminate(proc, grace=0.5)
        self.processes.clear()
