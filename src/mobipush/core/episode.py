"""The episode loop and stop rule of design.md section 2: one implementation for every controller and plant.

An episode ends at the first of: reached (object within 0.05 m of the goal), collision (obstacle scenes),
contact lost (off the bumper for more than 0.5 s continuously), settled (within 1.0 m and its goal
distance has not decreased for 1.0 s) or timeout (30 s, 90 s with obstacles). Beside design.md's rules, the
harness stops every controller under the same two conditions (the MPPI's own stop, made everyone's): arrived
(within 0.09 m) and stalled (within 0.4 m, and less than 0.03 m closer over the last 1.5 s); turning both off
(:data:`OWN_STOP`) leaves each controller to stop itself, as design.md alone does. Then the robot is
commanded to stop and the object comes to rest; the metrics of section 4.3 come from the whole record.

Experiments, the demo, data collection (with its own :class:`EpisodeProtocol`) and the Gymnasium
environment's termination (:class:`ContactLossTimer`) all use what is here.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Protocol

import numpy as np

from mobipush.core.protocols import Controller, Plant
from mobipush.core.state import PushState
from mobipush.errors import InputError

_EPS = 1e-9

THESIS_GOALS: tuple[tuple[float, float], ...] = ((3.0, 0.0), (2.0, 1.0), (4.0, 2.0), (5.5, 2.0), (3.0, -1.0), (3.0, -1.5))
"""The six goals of Figure 4.6 [m]."""


@dataclass(frozen=True)
class EpisodeProtocol:
    """Stop rule and success thresholds (design.md section 2); ``None`` turns a rule off.

    Args:
        reach_radius: the episode ends once the object is this close to the goal [m].
        settle_radius: ... or once within this distance its goal distance has not decreased by more than
            ``settle_tolerance`` for ``settle_time`` seconds [m].
        timeout: longest push [s].
        contact_loss_time: the object may be off the bumper this long (continuously) [s]; 0 ends the
            episode at the first period without contact.
        success_radius: success needs a final distance below this [m] (the thesis's 1.0 m).
        rest_speed: after the push the robot stops until the object moves slower than this [m/s] ...
        rest_timeout: ... or for at most this long [s]; 0 skips the rest phase.
        stop_on_collision: a robot or object collision with an obstacle ends the episode.
        stop_when_done: end when the controller reports ``diagnostics.done`` (its own stop rule).
        arrival_radius: the push ends ("arrived") once the object is this close to the goal [m] ...
        stall_radius: ... or ("stalled") once, within this distance [m], the object has come less than
            ``stall_progress`` [m] closer over the last ``stall_window`` [s]: it is then being nudged past the
            goal, millimetres a second. None turns either rule off.
        yaw_tolerance: a goal with a heading (a pose goal) succeeds only with the object's final heading within
            this many degrees of it, besides the distance thresholds; a point goal asks for no heading.
    """

    reach_radius: float | None = 0.05
    settle_radius: float | None = 1.0
    settle_time: float = 1.0
    settle_tolerance: float = 1e-3
    timeout: float = 30.0
    contact_loss_time: float | None = 0.5
    success_radius: float = 1.0
    rest_speed: float = 1e-3
    rest_timeout: float = 5.0
    stop_on_collision: bool = True
    stop_when_done: bool = False
    arrival_radius: float | None = 0.09  # DEFAULT_ARRIVAL_RADIUS
    stall_radius: float | None = 0.4
    stall_window: float = 1.5
    stall_progress: float = 0.03
    yaw_tolerance: float = 10.0

    def __post_init__(self) -> None:
        for name in ("reach_radius", "settle_radius", "settle_time", "settle_tolerance", "timeout",
                     "success_radius", "rest_speed", "arrival_radius", "stall_radius", "stall_window",
                     "stall_progress", "yaw_tolerance"):
            value = getattr(self, name)
            if value is None and name in ("reach_radius", "settle_radius", "arrival_radius", "stall_radius"):
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"episode protocol {name}={value} must be positive")
        for name in ("contact_loss_time", "rest_timeout"):
            value = getattr(self, name)
            if value is None and name == "contact_loss_time":
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise InputError(f"episode protocol {name}={value} must be >= 0")

    def steps(self, dt: float) -> int:
        """Control periods of the longest push."""
        return int(round(self.timeout / dt))

    def to_dict(self) -> dict:
        return asdict(self)


OBSTACLE_PROTOCOL = EpisodeProtocol(timeout=90.0)
"""The protocol in scenes with obstacles: a 90 s timeout."""

DEFAULT_ARRIVAL_RADIUS = 0.09
"""The shared stop's arrival radius [m] (README, "Tuning the controller")."""

OWN_STOP = {"arrival_radius": None, "stall_radius": None}
"""Protocol changes that leave each controller to stop itself (design.md section 2 alone)."""

ARRIVAL_RADIUS_RANGE = (0.005, 1.0)
"""The arrival radii [m] a push may be given (below 5 mm the mocap's noise decides; above 1 m it is no placement)."""


def checked_arrival_radius(radius, name: str = "arrival_radius") -> float:
    """``radius`` as a float [m], or an InputError that names ``name`` when it is not a number in
    :data:`ARRIVAL_RADIUS_RANGE`."""
    low, high = ARRIVAL_RADIUS_RANGE
    if isinstance(radius, bool) or not isinstance(radius, int | float) or not (
            math.isfinite(radius) and low <= radius <= high):
        raise InputError(f"{name}={radius!r} must be in [{low:g}, {high:g}] m")
    return float(radius)


def arrival_stop(radius: float) -> dict:
    """The protocol fields of a shared stop at ``radius`` [m]: ``arrival_radius``, and below the protocol's reach
    radius (0.05 m) that one too, so the push ends at the radius asked for and not before."""
    if radius == DEFAULT_ARRIVAL_RADIUS:
        return {}
    return {"arrival_radius": radius, "reach_radius": min(EpisodeProtocol.reach_radius, radius)}


FAILED_STOP = "controller_failed"
"""The stop reason when the controller reports it cannot go on (``diagnostics.failed``)."""

CLEAN_STOPS = ("reached", "arrived", "stalled", "settled", "done")
"""Stop reasons of an episode that can succeed (the others: timeout, contact lost, collision)."""


class ContactLossTimer:
    """How long the object has been off the bumper, continuously; ``lost`` once past ``limit`` seconds."""

    def __init__(self, limit: float, dt: float):
        self.limit, self.dt = limit, dt
        self.off_for = 0.0

    def clear(self) -> None:
        self.off_for = 0.0

    def update(self, in_contact: bool) -> bool:
        """Record one control period; True when contact has now been lost for longer than the limit."""
        self.off_for = 0.0 if in_contact else self.off_for + self.dt
        return self.off_for > self.limit + _EPS


class ProgressWatch:
    """Decides when pushing near the goal has stalled (the protocol's stall rule, and the MPPI's own).

    Keeps ``(time, goal distance)`` of the last ``window`` seconds while the object is within ``radius``;
    once stalled it stays stalled until :meth:`clear`.
    """

    def __init__(self, radius: float, window: float, progress: float):
        self.radius, self.window, self.progress = radius, window, progress
        self._history: deque[tuple[float, float]] = deque()
        self._stalled = False

    def clear(self) -> None:
        self._history.clear()
        self._stalled = False

    def stalled(self, time_s: float, distance: float) -> bool:
        """Record a distance at state time ``time_s`` and say whether pushing has stalled."""
        if self._stalled or self.radius <= 0:
            return self._stalled
        if distance >= self.radius:
            self._history.clear()
            return False
        if self._history and time_s <= self._history[-1][0]:
            return False  # a repeated (stale) state says nothing new
        self._history.append((time_s, distance))
        while len(self._history) > 1 and time_s - self._history[1][0] >= self.window:
            self._history.popleft()
        start_time, start_distance = self._history[0]
        if time_s - start_time >= self.window - 1e-9 and start_distance - distance < self.progress:
            self._stalled = True
        return self._stalled


class StopRule:
    """Decides, period by period, whether and why an episode ends under an :class:`EpisodeProtocol`."""

    def __init__(self, protocol: EpisodeProtocol, goal, dt: float):
        self.protocol, self.dt = protocol, dt
        self.goal = np.asarray(goal, dtype=float)[0:2]  # a pose goal's heading is scored at the end, not a stop
        limit = protocol.contact_loss_time
        self._contact = ContactLossTimer(limit, dt) if limit is not None else None
        self._best = math.inf
        self._since_improvement = 0.0
        self._progress = ProgressWatch(protocol.stall_radius or 0.0, protocol.stall_window, protocol.stall_progress)

    def start(self, state: PushState) -> None:
        """The state the episode starts from."""
        self._best = state.goal_distance(self.goal)
        self._since_improvement = 0.0
        self._progress.clear()
        self._progress.stalled(float(state.time), self._best)
        if self._contact is not None:
            self._contact.clear()

    def update(self, state: PushState) -> str | None:
        """The stop reason after a period that ended in ``state``, or None to go on."""
        p = self.protocol
        dist = state.goal_distance(self.goal)
        lost = self._contact.update(state.in_contact) if self._contact is not None else False
        if dist < self._best - p.settle_tolerance:
            self._best, self._since_improvement = dist, 0.0
        else:
            self._since_improvement += self.dt
        stalled = self._progress.stalled(float(state.time), dist)
        if p.reach_radius is not None and dist < p.reach_radius:
            return "reached"
        if p.stop_on_collision and (state.robot_collision or state.object_collision):
            return "collision"
        if lost:
            return "contact_lost"
        if p.arrival_radius is not None and dist < p.arrival_radius:
            return "arrived"
        if stalled:
            return "stalled"
        if p.settle_radius is not None and dist < p.settle_radius and self._since_improvement >= p.settle_time - _EPS:
            return "settled"
        return None


@dataclass
class EpisodeResult:
    """Metrics of one episode (section 4.3) and its record."""

    controller: str
    goal: tuple[float, ...]
    """``(x, y)``, or ``(x, y, yaw [deg])`` for a pose goal."""
    seed: int
    success: bool
    accuracy: float
    time: float
    path_length_object: float
    path_length_robot: float
    stop_reason: str
    success_at_0_2: bool
    success_at_0_1: bool
    steps: int
    yaw_error: float = 0.0
    """How far the object's final heading is off [deg, absolute]: off the goal's yaw for a pose goal; a point goal
    asks for none, so this is the heading change over the push (:func:`heading_change`)."""
    robot: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 5)))
    object: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 6)))
    commands: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))

    def metrics(self) -> dict:
        """The JSON-able metrics (no trajectories)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()
                if k not in ("robot", "object", "commands")}


def path_length(points: np.ndarray) -> float:
    """Summed segment lengths of a path ``(T, 2+)``."""
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points[:, 0:2], axis=0), axis=1).sum())


def pushing_time(commands: np.ndarray, dt: float) -> float:
    """Time between the first and the last non-zero command [s] (0 if none)."""
    moving = np.nonzero(np.any(np.abs(commands) > _EPS, axis=1))[0]
    if len(moving) == 0:
        return 0.0
    return float((moving[-1] - moving[0] + 1) * dt)


StepObserver = Callable[[PushState, np.ndarray, PushState], None]
"""Called as ``observer(state, command, next_state)`` after every period of the push (not of the rest)."""


class Sensor(Protocol):
    """What stands between the true state and the controller (:class:`mobipush.faults.SensorChannel`: noise,
    dropouts, latency): ``start`` with the first true state, then ``observe`` every period's; each returns the
    state the controller is handed."""

    def start(self, state: PushState) -> PushState: ...

    def observe(self, state: PushState) -> PushState: ...


def checked_goal(goal, heading: bool = False) -> np.ndarray:
    """The goal as a float array ``(2,)``, or with ``heading`` also ``(3,)``: a pose goal ``(x, y, yaw)`` [m, m,
    rad]; InputError when it is not two (or three) finite numbers."""
    arr = np.asarray(goal, dtype=float)
    shapes = ((2,), (3,)) if heading else ((2,),)
    if arr.shape not in shapes or not np.all(np.isfinite(arr)):
        what = "two or three (x, y, yaw)" if heading else "two"
        raise InputError(f"goal must be {what} finite numbers, got {np.asarray(goal).tolist()}")
    return arr


def takes_heading(controller) -> bool:
    """Whether ``controller`` plans for a goal's heading (its ``takes_heading``; a controller without one does not)."""
    return bool(getattr(controller, "takes_heading", False))


def check_heading_support(controller, goal, name: str = "controller") -> None:
    """InputError when ``goal`` has a heading and ``controller`` cannot take one: a pose goal is never scored on the
    position alone for a controller that ignores its heading."""
    if len(goal) == 3 and not takes_heading(controller):
        raise InputError(f"{name} does not take a goal heading: a pose goal (x, y, yaw) is not applicable to it "
                         f"(give a point goal X,Y, or a controller that takes headings: mppi)")


def yaw_error(obj: np.ndarray, goal) -> float:
    """The final heading error [deg, absolute, in [0, 180]] of an object path ``(N, >=3)``: off the goal's yaw for a
    pose goal ``(x, y, yaw [rad])``, the heading change over the push for a point goal (:func:`heading_change`)."""
    if len(goal) == 3 and len(obj):
        return round(abs(math.degrees(math.remainder(float(obj[-1, 2] - goal[2]), math.tau))), 6)
    return heading_change(obj)


GOAL_REACH_FRACTION = 0.8
"""A goal is accepted up to this fraction of the distance the robot covers at full speed in the timeout."""

GOAL_REACH_MIN_TIMEOUT = 30.0
"""Timeouts shorter than this (quick tests, cut-short episodes) do not shrink the reach [s]."""


def goal_reach(v_max: float, timeout: float) -> float:
    """The farthest goal from the object's start an episode accepts [m]: ``GOAL_REACH_FRACTION * v_max *
    max(timeout, GOAL_REACH_MIN_TIMEOUT)`` (12 m for the sim limits' 0.5 m/s and the 30 s timeout, 7.2 m for the
    real 0.3 m/s, 36 m in a 90 s obstacle scene; the farthest Figure 4.6 goal is 5.85 m away)."""
    return GOAL_REACH_FRACTION * v_max * max(timeout, GOAL_REACH_MIN_TIMEOUT)


def check_goal_reach(goal, v_max: float, timeout: float, start=(0.0, 0.0)) -> np.ndarray:
    """The goal as an array ``(2,)`` (or ``(3,)``, a pose goal); InputError when it is not two (or three) finite
    numbers or lies beyond :func:`goal_reach` of ``start`` (the object's start, the origin of W by the episode
    protocol)."""
    arr = checked_goal(goal, heading=True)
    distance = float(np.hypot(*(arr[0:2] - np.asarray(start, dtype=float))))
    reach = goal_reach(v_max, timeout)
    if distance > reach:
        raise InputError(f"goal ({arr[0]:g}, {arr[1]:g}) is {distance:.3g} m from the object's start, beyond the "
                         f"{reach:.3g} m an episode can reach ({GOAL_REACH_FRACTION:g} x v_max {v_max:g} m/s x "
                         f"timeout {max(timeout, GOAL_REACH_MIN_TIMEOUT):g} s)")
    return arr


def run_plant_episode(plant: Plant, controller: Controller, goal, protocol: EpisodeProtocol | None = None,
                observer: StepObserver | None = None, seed: int = 0, name: str = "controller",
                sensor: Sensor | None = None) -> EpisodeResult:
    """Run one episode on a plant that has just been reset, from its current state.

    The controller is not reset here (the caller decides how: ``reset(seed)`` for a reproducible episode).

    Args:
        plant: where the commands go (:class:`mobipush.world.World`, or the robot).
        controller: what computes them.
        goal: ``(x, y)`` of the object in W [m].
        protocol: the stop rule (default: design.md section 2).
        observer: sees every ``(state, command, next_state)`` of the push.
        seed, name: recorded in the result.
        sensor: what the controller sees instead of the true state (:mod:`mobipush.faults`); the stop rule
            and the record keep the true states.
    """
    loop = EpisodeLoop(plant, goal, protocol, observer, seed, name, sensor)
    check_heading_support(controller, loop.goal, name)
    while loop.pushing:
        command = controller.act(loop.observed, loop.goal)
        if getattr(getattr(controller, "diagnostics", None), "failed", None):  # (a third-party one may lack it)
            loop.end(FAILED_STOP)
            break
        if loop.protocol.stop_when_done and controller.diagnostics.done:
            loop.end("done")
            break
        loop.advance(command)
    return loop.finish()


class EpisodeLoop:
    """One episode of :func:`run_plant_episode`, period by period, for a caller that computes the commands itself
    (:mod:`mobipush.experiments.batched` steps many episodes in lockstep and plans for them together).

    ``state`` is the true state after the last period and ``observed`` what the controller acts on next (the same
    state without a ``sensor``); :meth:`advance` applies a command for one period and applies the stop rule; once
    ``pushing`` is False, :meth:`finish` lets the object come to rest and scores the episode.
    """

    def __init__(self, plant: Plant, goal, protocol: EpisodeProtocol | None = None,
                 observer: StepObserver | None = None, seed: int = 0, name: str = "controller",
                 sensor: Sensor | None = None):
        self.plant, self.observer, self.seed, self.name = plant, observer, seed, name
        self.goal = checked_goal(goal, heading=True)
        self.protocol = protocol or EpisodeProtocol()
        self.dt = plant.control_dt
        self._limits = plant.limits
        self.state = plant.state
        self.sensor = sensor
        self.observed = sensor.start(self.state) if sensor is not None else self.state
        self._rule = StopRule(self.protocol, self.goal, self.dt)
        self._rule.start(self.state)
        self._robots, self._objects, self._commands = [self.state.robot], [self.state.object], []
        self._periods_left = self.protocol.steps(self.dt)
        self.reason = "timeout"
        self.pushing = self._periods_left > 0

    def advance(self, command) -> None:
        """Apply ``command`` (clipped to the plant's limits) for one control period."""
        if not self.pushing:
            raise RuntimeError("EpisodeLoop.advance after the push ended")
        command = self._limits.clip_command(np.asarray(command, dtype=float))
        next_state = self.plant.step(command)
        if self.observer is not None:
            self.observer(self.state, command, next_state)
        self.state = next_state
        self.observed = self.sensor.observe(next_state) if self.sensor is not None else next_state
        self._commands.append(command)
        self._robots.append(next_state.robot)
        self._objects.append(next_state.object)
        self._periods_left -= 1
        stop = self._rule.update(next_state)
        if stop is not None:
            self.end(stop)
        elif self._periods_left <= 0:
            self.pushing = False  # timeout

    def end(self, reason: str) -> None:
        """End the push now, for ``reason``."""
        self.reason, self.pushing = reason, False

    def finish(self) -> EpisodeResult:
        """Stop the robot, let the object come to rest (at most ``rest_timeout``) and score the episode."""
        protocol, dt = self.protocol, self.dt
        for _ in range(int(round(protocol.rest_timeout / dt))):  # stop the robot; let the object come to rest
            state = self.plant.step((0.0, 0.0))
            self._commands.append(np.zeros(2))
            self._robots.append(state.robot)
            self._objects.append(state.object)
            if np.hypot(*state.object[3:5]) < protocol.rest_speed and abs(state.object[5]) < protocol.rest_speed * 10:
                break
        return episode_result(self.name, self.goal, self.seed, self.reason, np.array(self._robots),
                              np.array(self._objects),
                              np.array(self._commands) if self._commands else np.zeros((0, 2)), protocol, dt)


def episode_result(name: str, goal, seed: int, reason: str, robot: np.ndarray, obj: np.ndarray, commands: np.ndarray,
                   protocol: EpisodeProtocol, dt: float) -> EpisodeResult:
    """The section 4.3 metrics of a recorded episode: states ``robot (N, 5)``, ``object (N, 6)`` (the last
    row the resting state), ``commands (M, 2)``, and why the push ended (``reason``). The in-process loop
    and a recording read back from a dataset (the ROS data saver's) score an episode alike.

    A pose goal ``(x, y, yaw [rad])`` succeeds (at every threshold) only with ``yaw_error`` within the protocol's
    ``yaw_tolerance``; its record's ``goal`` is ``(x, y, yaw [deg])``."""
    goal = checked_goal(goal, heading=True)
    accuracy = float(np.hypot(*(obj[-1, 0:2] - goal[0:2])))
    heading_error = yaw_error(obj, goal)
    clean = reason in CLEAN_STOPS and (len(goal) == 2 or heading_error <= protocol.yaw_tolerance)
    return EpisodeResult(
        controller=name, goal=record_goal(goal), seed=int(seed),
        success=bool(clean and accuracy < protocol.success_radius), accuracy=accuracy,
        time=pushing_time(commands, dt), path_length_object=path_length(obj),
        path_length_robot=path_length(robot), stop_reason=reason,
        success_at_0_2=bool(clean and accuracy < 0.2), success_at_0_1=bool(clean and accuracy < 0.1),
        steps=len(commands), yaw_error=heading_error, robot=robot, object=obj, commands=commands,
    )


def record_goal(goal) -> tuple[float, ...]:
    """A goal as records keep it: ``(x, y)``, or ``(x, y, yaw [deg])`` for a pose goal ``(x, y, yaw [rad])``."""
    if len(goal) == 3:
        return float(goal[0]), float(goal[1]), round(math.degrees(float(goal[2])), 9)
    return float(goal[0]), float(goal[1])


def goal_label(goal) -> str:
    """A record's goal for tables and plots: ``(3, 0)``, or ``(3, 0, 30 deg)`` for a pose goal."""
    if len(goal) == 3:
        return f"({goal[0]:g}, {goal[1]:g}, {goal[2]:g} deg)"
    return f"({goal[0]:g}, {goal[1]:g})"


def pose_goal(goal) -> np.ndarray:
    """A goal as records and suites write it (``(x, y)`` or ``(x, y, yaw [deg])``) as controllers take it: ``(2,)``
    or ``(3,)`` with the yaw in radians."""
    arr = checked_goal(goal, heading=True).copy()
    if len(arr) == 3:
        arr[2] = math.radians(arr[2])
    return arr


def heading_change(obj: np.ndarray) -> float:
    """``|theta_end - theta_start|`` of an object path ``(N, >=3)``, wrapped to [0, 180] degrees (0 for no path)."""
    if len(obj) == 0:
        return 0.0
    return round(abs(math.degrees(math.remainder(float(obj[-1, 2] - obj[0, 2]), math.tau))), 6)
