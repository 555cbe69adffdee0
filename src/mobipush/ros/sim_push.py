"""One push over ROS on the simulated lab: ``roscore``, ``sim_lab.launch``, the episode read back from the data saver.

What ``mobipush ros-sim`` runs, and the end-to-end check that the middleware costs nothing: the result is scored
from the dataset the ``data_saver`` node wrote (the estimated states a real lab would have), by the same
:func:`~mobipush.core.episode.episode_result` as an in-process episode.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mobipush.core.episode import (
    DEFAULT_ARRIVAL_RADIUS,
    EpisodeProtocol,
    EpisodeResult,
    arrival_stop,
    checked_goal,
)
from mobipush.errors import InputError
from mobipush.ros.lab import check_ros2_options, cpu_pinning
from mobipush.ros.recorder import EpisodeRecorder, recorded_episode_result
from mobipush.ros.stack import RosStack
from mobipush.spec.robots import parse_robot_spec

STARTUP_ALLOWANCE = 60.0
"""Seconds allowed beyond the episode itself for nodes to start (model loading) and stop [s]."""


@dataclass
class RosSimRun:
    """An episode over ROS and how the controller node kept time.

    Attributes:
        result: the episode's metrics, from the recorded dataset.
        episode: its id in ``out``.
        out: the dataset folder (with ``bags/``).
        latencies: the controller node's state-in to ``cmd_vel``-out times [s], one per command while pushing.
        state_times: the times of the states those commands answered [s] (a gap > 0.15 s: a state was skipped).
        state_ages: ROS time from the mocap poses a state rests on to its command going out [s] (estimator phase,
            transport and planning together).
        act_times: of each latency, the controller's own ``act`` [s].
        mocap_to_cmd: wall-clock time from the mocap frame each command's state rests on leaving ``sim_bridge`` to
            the command leaving the controller [s] (the estimator, the middleware twice and the step).
        logs: the folder of the ROS logs (removed after a successful run unless ``log_dir`` was given).
        act_cpu_times: of each ``act``, the CPU time of the controller's thread [s]: less than ``act_times`` by
            the time other processes or threads took the core from it.
        node_cpu: over ROS 2, the share of one core each node's process used over the middle half of the run
            (:class:`~mobipush.ros.processes.CpuMeter`); empty over ROS 1 (roslaunch owns the node processes).
        controller_threads: the torch threads the controller node planned on (None: not in its log).
    """

    result: EpisodeResult
    episode: int
    out: Path
    latencies: np.ndarray
    state_times: np.ndarray
    state_ages: np.ndarray
    act_times: np.ndarray
    logs: Path
    mocap_to_cmd: np.ndarray = field(default_factory=lambda: np.zeros(0))
    node_cpu: dict[str, float] = field(default_factory=dict)
    act_cpu_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    controller_threads: int | None = None

    def latency_summary(self) -> dict:
        lat = self.latencies
        if lat.size == 0:
            return {"commands": 0}
        gaps = np.diff(self.state_times) if self.state_times.size > 1 else np.zeros(0)
        return {"commands": int(lat.size), "median_ms": float(np.median(lat) * 1e3),
                "p95_ms": float(np.percentile(lat, 95) * 1e3), "max_ms": float(lat.max() * 1e3),
                "over_100ms": int(np.sum(lat > 0.1)), "skipped_states": int(np.sum(gaps > 0.15)),
                "state_age_median_ms": float(np.median(self.state_ages) * 1e3) if self.state_ages.size else None,
                "state_age_max_ms": float(self.state_ages.max() * 1e3) if self.state_ages.size else None,
                "act_median_ms": float(np.median(self.act_times) * 1e3) if self.act_times.size else None,
                **({"act_cpu_median_ms": float(np.median(self.act_cpu_times) * 1e3)}
                   if self.act_cpu_times.size else {}),
                **mocap_summary(self.mocap_to_cmd, self.act_times, gaps),
                **({"node_cpu_share": dict(self.node_cpu)} if self.node_cpu else {}),
                **({"controller_threads": self.controller_threads} if self.controller_threads else {})}


def frame_latencies(frame_log: Path, latency_log: dict) -> np.ndarray:
    """Per command, wall-clock seconds from its state's mocap frame leaving the bridge to the command leaving the
    controller (empty without both logs)."""
    if not frame_log.is_file() or not latency_log.get("sent_wall_s"):
        return np.zeros(0)
    frames = json.loads(frame_log.read_text())
    stamps, walls = np.asarray(frames["stamps_s"]), np.asarray(frames["wall_s"])
    state_times, sent = np.asarray(latency_log["state_times_s"]), np.asarray(latency_log["sent_wall_s"])
    index = np.clip(np.searchsorted(stamps, state_times - 1e-6), 0, len(stamps) - 1)
    known = np.abs(stamps[index] - state_times) < 1e-6
    return (sent - walls[index])[known]


def mocap_summary(mocap_to_cmd: np.ndarray, act: np.ndarray, gaps: np.ndarray) -> dict:
    """The mocap-to-command distribution, its median less the step's (the middleware's and the estimator's
    share) and the missed 10 Hz deadlines (a command over 0.1 s after its frame, or a state left unanswered)."""
    if mocap_to_cmd.size == 0:
        return {}
    return {"mocap_to_cmd_median_ms": float(np.median(mocap_to_cmd) * 1e3),
            "mocap_to_cmd_p95_ms": float(np.percentile(mocap_to_cmd, 95) * 1e3),
            "mocap_to_cmd_max_ms": float(mocap_to_cmd.max() * 1e3),
            "middleware_share_ms": float((np.median(mocap_to_cmd) - np.median(act)) * 1e3) if act.size else None,
            "missed_deadlines": int(np.sum(mocap_to_cmd > 0.1) + np.sum(gaps > 0.15))}


def run_ros_sim(goal, out: str | Path, seed: int = 0, controller: str = "mppi", scene: str | None = None,
                obj: str = "box", samples: int = 256, profile: str = "sim", model: str = "default",
                rate: float = 1.0, timeout: float | None = None, log_dir: str | Path | None = None,
                corridor_from: str = "", pin_cpus: bool = False, ros: int = 1, robot: str = "husky",
                arrival_radius: float = DEFAULT_ARRIVAL_RADIUS, threads: int = 1) -> RosSimRun:
    """Push once over ROS on the simulated lab and return the recorded episode.

    Args:
        goal: ``(x, y)`` of the object [m].
        out: the data saver's dataset folder (episodes are appended).
        seed: the Table 4.2 start, the world and the controller's sampling.
        controller: a registered pushing controller.
        scene: a shipped scene or scene file (obstacles; the controller plans its corridor).
        profile: ``sim`` or ``real`` (limits and noise of ``config/PROFILE.yaml``).
        rate: simulated seconds per wall second.
        timeout: the episode protocol's timeout [s] (30, or 90 with a scene).
        corridor_from: with a scene, ``scan`` runs the corridor_planner node on the simulated LiDAR and the
            controller plans on its costmap (``scene``: on the scene's map served by that node); empty: the
            controller plans on the scene's known obstacles itself.
        pin_cpus: the controller node on CPU 0 alone and the lab's nodes on the others (``taskset``), as a robot's
            computer would give its controller a core of its own (needs two or more CPUs).
        ros: 2 (ROS 2 Jazzy over DDS, on a private domain) or 1 (a private ``roscore``).
        robot: the robot spec (ROS 2; ROS 1's launch files run the Husky).
        arrival_radius: the shared stop's arrival radius [m] (ROS 2; ROS 1 runs the default 0.09 m).
        threads: the controller node's torch threads (its ``threads`` parameter).
    """
    goal = checked_goal(goal)
    if profile not in ("sim", "real"):
        raise InputError(f"profile {profile!r} must be sim or real")
    if not (math.isfinite(rate) and 0.05 <= rate <= 20):
        raise InputError(f"rate={rate} must be in [0.05, 20]")
    timeout = timeout if timeout is not None else (90.0 if scene else 30.0)
    if corridor_from not in ("", "scan", "scene") or (corridor_from and not scene):
        raise InputError(f"corridor_from={corridor_from!r} must be '', 'scan' or 'scene', and needs a scene")
    pinning = cpu_pinning(pin_cpus)
    if ros not in (1, 2):
        raise InputError(f"ros={ros} must be 1 or 2")
    parse_robot_spec(robot)
    arrival_radius = check_ros2_options(ros, robot, arrival_radius)
    if not isinstance(threads, int) or threads < 1:
        raise InputError(f"threads={threads!r} must be an integer >= 1")
    out = Path(out).resolve()
    episode = EpisodeRecorder(out).next_episode_id()
    frames = Path(tempfile.mkdtemp(prefix="mobipush-frames-")) / "frames.json"
    args = dict(frame_log=str(frames), goal=f"{goal[0]},{goal[1]}", seed=int(seed), controller=controller,
                scene=scene or "", obj=obj, samples=int(samples), profile=profile, model=model, out=str(out),
                rate=rate, timeout=timeout, corridor_from=corridor_from, threads=str(threads), **pinning,
                **({"robot": robot} if robot != "husky" else {}),
                **({"arrival_radius": arrival_radius} if arrival_radius != DEFAULT_ARRIVAL_RADIUS else {}))
    finished = (_run_ros1 if ros == 1 else _run_ros2)(args, episode, timeout / rate + STARTUP_ALLOWANCE, log_dir)
    logs, latency_log, failed, node_cpu = finished
    if failed:
        raise RuntimeError(f"the simulated lab did not finish the episode ({failed}); see the logs in {logs}")
    result = recorded_episode_result(out, episode, EpisodeProtocol(timeout=timeout, **arrival_stop(arrival_radius)),
                                    name=controller)
    log = json.loads(latency_log.read_text()) if latency_log.is_file() else {}
    mocap_to_cmd = frame_latencies(frames, log)
    shutil.rmtree(frames.parent, ignore_errors=True)
    if log_dir is None:  # a temporary log folder is kept only when something went wrong
        shutil.rmtree(logs, ignore_errors=True)
    return RosSimRun(result, episode, out, np.array(log.get("latencies_s", [])), np.array(log.get("state_times_s", [])),
                     np.array(log.get("state_ages_s", [])), np.array(log.get("act_s", [])), logs, mocap_to_cmd,
                     node_cpu, np.array(log.get("act_cpu_s", []), dtype=float), log.get("torch_threads"))


def _run_ros1(args: dict, episode: int, limit: float, log_dir) -> tuple[Path, Path, str | None, dict]:
    with RosStack(log_dir) as ros:
        latency_log = ros.log_dir / f"latency-{episode:06d}.json"
        lab = ros.launch("sim_lab.launch", latency_log=str(latency_log), **args)
        code = ros.wait(lab, limit)
    return ros.log_dir, latency_log, "timed out" if code is None else None, {}


def _run_ros2(args: dict, episode: int, limit: float, log_dir) -> tuple[Path, Path, str | None, dict]:
    import time

    from mobipush.ros.launch_plan import sim_lab_plan
    from mobipush.ros.stack2 import Ros2Stack, private_domain_id

    with Ros2Stack(private_domain_id(), log_dir) as ros:
        latency_log = ros.log_dir / f"latency-{episode:06d}.json"
        plan = sim_lab_plan(latency_log=str(latency_log), exit_when_saved="true", **args)
        procs = ros.launch(plan)
        deadline = time.monotonic() + limit
        failed = ros.watch(procs, until=deadline, ends_with="data_saver")
        if failed is None and procs["data_saver"].poll() is None:
            failed = "timed out"
    failed = failed and (failed if failed == "timed out" else f"{failed} exited early")
    return ros.log_dir, latency_log, failed, ros.cpu.shares()
