"""The episode protocol of design.md section 2, identical for every controller.

An episode ends at the first of: reached (object within 0.05 m of the goal), settled (within 1.0 m and
its goal distance has not decreased for 1.0 s), timeout (30 s, 90 s with obstacles), contact lost (off
the bumper for more than 0.5 s continuously) or collision (obstacle scenes). Then the robot is commanded
to stop and the object comes to rest; the metrics of section 4.3 are computed from the whole record.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Protocol

import numpy as np

from mobipush.errors import InputError
from mobipush.world import PushState, Scenario, World, sample_initial_condition


class Controller(Protocol):
    def reset(self) -> None: ...

    def act(self, state: PushState, goal) -> np.ndarray: ...


@dataclass(frozen=True)
class EpisodeProtocol:
    """Stop rule and success thresholds (design.md section 2)."""

    reach_radius: float = 0.05
    settle_radius: float = 1.0
    settle_time: float = 1.0
    settle_tolerance: float = 1e-3
    timeout: float = 30.0
    contact_loss_time: float = 0.5
    success_radius: float = 1.0
    rest_speed: float = 1e-3
    rest_timeout: float = 5.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"episode protocol {name}={value} must be positive")


OBSTACLE_PROTOCOL = EpisodeProtocol(timeout=90.0)


@dataclass
class EpisodeResult:
    """Metrics of one episode (section 4.3) and its record."""

    controller: str
    goal: tuple[float, float]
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
    moving = np.nonzero(np.any(np.abs(commands) > 1e-9, axis=1))[0]
    if len(moving) == 0:
        return 0.0
    return float((moving[-1] - moving[0] + 1) * dt)


def run_episode(controller: Controller, goal, seed: int, scenario: Scenario | None = None,
                protocol: EpisodeProtocol | None = None, name: str = "controller",
                initial_condition=None) -> EpisodeResult:
    """Run one episode of the protocol from the Table 4.2 initial condition of ``seed``.

    Args:
        controller: anything with ``reset()`` and ``act(state, goal)``.
        goal: ``(x, y)`` [m].
        seed: fixes the initial condition and the world's friction and noise.
        scenario: the world (its seed is replaced by ``seed``).
        protocol: stop rule (default: design.md section 2; 90 s timeout when there are obstacles).
        initial_condition: overrides the sampled Table 4.2 condition.
    """
    goal = np.asarray(goal, dtype=float)
    if goal.shape != (2,) or not np.all(np.isfinite(goal)):
        raise InputError(f"goal must be two finite numbers, got {np.asarray(goal).tolist()}")
    base = scenario or Scenario()
    world = World(replace(base, seed=int(seed)))
    if protocol is None:
        protocol = OBSTACLE_PROTOCOL if base.obstacles else EpisodeProtocol()
    init = initial_condition or sample_initial_condition(int(seed), world.spec.face_length)
    state = world.reset(goal=tuple(goal), robot_angle=init.robot_angle, object_angle=init.object_angle,
                        contact_offset=init.contact_offset, seed=int(seed))
    controller.reset()
    dt = world.control_dt
    robots, objects, commands = [state.robot], [state.object], []
    best = np.hypot(*(state.object[0:2] - goal))
    since_improvement = lost_for = 0.0
    reason = "timeout"
    for _ in range(int(round(protocol.timeout / dt))):
        command = np.asarray(controller.act(state, goal), dtype=float)
        state = world.step(command)
        commands.append(world.limits.clip_command(command))
        robots.append(state.robot)
        objects.append(state.object)
        dist = float(np.hypot(*(state.object[0:2] - goal)))
        lost_for = 0.0 if state.in_contact else lost_for + dt
        if dist < best - protocol.settle_tolerance:
            best, since_improvement = dist, 0.0
        else:
            since_improvement += dt
        if dist < protocol.reach_radius:
            reason = "reached"
        elif state.robot_collision or state.object_collision:
            reason = "collision"
        elif lost_for > protocol.contact_loss_time + 1e-9:
            reason = "contact_lost"
        elif dist < protocol.settle_radius and since_improvement >= protocol.settle_time - 1e-9:
            reason = "settled"
        else:
            continue
        break
    # stop the robot and let the object come to rest
    for _ in range(int(round(protocol.rest_timeout / dt))):
        state = world.step((0.0, 0.0))
        commands.append(np.zeros(2))
        robots.append(state.robot)
        objects.append(state.object)
        if np.hypot(*state.object[3:5]) < protocol.rest_speed and abs(state.object[5]) < protocol.rest_speed * 10:
            break
    robot_arr, obj_arr, cmd_arr = np.array(robots), np.array(objects), np.array(commands)
    accuracy = float(np.hypot(*(obj_arr[-1, 0:2] - goal)))
    clean = reason in ("reached", "settled")
    return EpisodeResult(
        controller=name, goal=(float(goal[0]), float(goal[1])), seed=int(seed),
        success=bool(clean and accuracy < protocol.success_radius), accuracy=accuracy,
        time=pushing_time(cmd_arr, dt), path_length_object=path_length(obj_arr), path_length_robot=path_length(robot_arr),
        stop_reason=reason, success_at_0_2=bool(clean and accuracy < 0.2), success_at_0_1=bool(clean and accuracy < 0.1),
        steps=len(cmd_arr), robot=robot_arr, object=obj_arr, commands=cmd_arr,
    )
