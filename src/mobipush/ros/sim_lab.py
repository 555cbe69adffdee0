"""The simulated lab: the MuJoCo world behind the same interface as the Husky and the motion-capture system.

It takes velocity commands as a Husky's base does (the last one holds until ``command_timeout``, then the
base stops by itself), advances the physics in slices of ``1 / mocap_rate`` seconds and gives the poses a
motion-capture system would stream: with the scenario's pose noise, and with dropouts (gaps of several
frames) when asked. The ROS ``sim_bridge`` node is this class between topics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from mobipush.core.state import PushState
from mobipush.errors import InputError
from mobipush.experiments.episode import collision_free_start
from mobipush.geometry import wrap_angle
from mobipush.world import LidarConfig, Scenario, World


@dataclass(frozen=True)
class SimLabConfig:
    """Args:
        mocap_rate: motion-capture frames per second (rounded to whole physics steps: 125 Hz at 4 ms).
        command_timeout: the base stops when no command came for this long [s] (a Husky's is 0.5 s).
        dropout_rate: probability per frame that a dropout burst starts.
        dropout_frames: frames a burst lasts.
        scan_rate: laser scans per second (0: none).
    """

    mocap_rate: float = 120.0
    command_timeout: float = 0.5
    dropout_rate: float = 0.0
    dropout_frames: int = 12
    scan_rate: float = 10.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mocap_rate) and 10.0 <= self.mocap_rate <= 1000.0):
            raise InputError(f"sim lab mocap_rate={self.mocap_rate} must be in [10, 1000] Hz")
        if not (math.isfinite(self.command_timeout) and self.command_timeout > 0):
            raise InputError(f"sim lab command_timeout={self.command_timeout} must be positive")
        if not (0.0 <= self.dropout_rate < 1.0) or self.dropout_frames < 1:
            raise InputError(f"sim lab dropout_rate={self.dropout_rate} must be in [0, 1), dropout_frames >= 1")
        if not (math.isfinite(self.scan_rate) and 0.0 <= self.scan_rate <= self.mocap_rate):
            raise InputError(f"sim lab scan_rate={self.scan_rate} must be in [0, mocap_rate]")


@dataclass(frozen=True)
class MocapFrame:
    """One slice of the lab.

    Attributes:
        time: simulated time [s].
        robot_pose, object_pose: ``(3,)`` ``[x, y, theta]`` as the mocap reports them (noisy), or None in a dropout.
        truth: the exact simulated state (for checks; a real lab has none).
        command: the command the base applied during the slice.
    """

    time: float
    robot_pose: np.ndarray | None
    object_pose: np.ndarray | None
    truth: PushState
    command: np.ndarray


class SimulatedLab:
    """A seeded episode of the simulated lab.

    Args:
        scenario: the world; its ``pose_noise`` becomes the mocap's noise (the world itself runs exact).
        goal, seed: the episode (the start is the seed's Table 4.2 start, redrawn clear of obstacles).
        config: rates, timeouts and dropouts.
    """

    def __init__(self, scenario: Scenario, goal, seed: int, config: SimLabConfig | None = None):
        self.config = config or SimLabConfig()
        self.noise = scenario.pose_noise
        self.world = World(replace(scenario, seed=int(seed), pose_noise=None))
        self.slice_substeps = max(1, int(round(1.0 / (self.config.mocap_rate * self.world.sim_dt))))
        self._rng = np.random.default_rng([int(seed), 120])
        collision_free_start(self.world, goal, int(seed))
        self._command = np.zeros(2)
        self._command_time = -math.inf
        self._dropout_left = 0
        self.mocap_enabled = True
        self._next_scan = 0.0

    @property
    def time(self) -> float:
        return self.world.state.time

    @property
    def slice_dt(self) -> float:
        """Simulated seconds per :meth:`advance` [s]."""
        return self.slice_substeps * self.world.sim_dt

    def command(self, command, time: float | None = None) -> None:
        """A ``cmd_vel`` arrived (at simulated ``time``, default now); non-finite commands are ignored."""
        cmd = np.asarray(command, dtype=float)
        if cmd.shape == (2,) and np.all(np.isfinite(cmd)):
            self._command = self.world.limits.clip_command(cmd)
            self._command_time = self.time if time is None else float(time)

    def applied_command(self) -> np.ndarray:
        """The command the base follows now: the last one, or zero once it is older than the timeout."""
        if self.time - self._command_time > self.config.command_timeout + 1e-9:
            return np.zeros(2)
        return self._command

    def advance(self) -> MocapFrame:
        """One slice of simulated time and the mocap frame at its end."""
        command = self.applied_command().copy()
        truth = self.world.advance(command, self.slice_substeps)
        robot_pose = object_pose = None
        if self.mocap_enabled and not self._dropped():
            robot_pose, object_pose = self._measure(truth.robot), self._measure(truth.object)
        return MocapFrame(truth.time, robot_pose, object_pose, truth, command)

    def scan_due(self) -> bool:
        """True once per ``1 / scan_rate`` of simulated time (call after :meth:`advance`)."""
        if self.config.scan_rate <= 0 or self.time + 1e-9 < self._next_scan:
            return False
        self._next_scan = self.time + 1.0 / self.config.scan_rate
        return True

    def scan(self, lidar: LidarConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
        return self.world.scan(lidar)

    def _dropped(self) -> bool:
        if self._dropout_left > 0:
            self._dropout_left -= 1
            return True
        if self.config.dropout_rate > 0 and self._rng.random() < self.config.dropout_rate:
            self._dropout_left = self.config.dropout_frames - 1
            return True
        return False

    def _measure(self, state: np.ndarray) -> np.ndarray:
        pose = np.array(state[0:3], dtype=float)
        if self.noise is not None:
            pose[0:2] += self._rng.normal(0.0, self.noise.position_std, 2)
            pose[2] = wrap_angle(pose[2] + self._rng.normal(0.0, self.noise.angle_std))
        return pose
