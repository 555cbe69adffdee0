"""The robot: unicycle dynamics (thesis eq 3.1), RK4 discretisation, limit profiles, Husky geometry.

All dynamics functions take numpy arrays or torch tensors batched over leading dimensions ``(...)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TypeVar

import numpy as np
import torch

from mobipush.geometry import wrap_angle

Array = TypeVar("Array", np.ndarray, torch.Tensor)

from mobipush.core.state import CONTROL_PERIOD  # noqa: E402,F401  (the one definition; re-exported here)


@dataclass(frozen=True)
class LimitProfile:
    """Velocity and acceleration limits of the base.

    Args:
        name: profile name, ``"sim"`` or ``"real"`` for the shipped ones.
        v_min, v_max: forward speed bounds [m/s]. The bumper only pushes, so ``v_min`` is 0 by default.
        omega_max: symmetric yaw-rate bound [rad/s].
        accel_max: forward acceleration bound [m/s^2].
        angular_accel_max: yaw acceleration bound [rad/s^2].
    """

    name: str
    v_min: float
    v_max: float
    omega_max: float
    accel_max: float
    angular_accel_max: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.v_min) and math.isfinite(self.v_max) and self.v_min <= 0.0 <= self.v_max):
            raise ValueError(f"LimitProfile {self.name!r}: need v_min <= 0 <= v_max (zero, the safety stop, must be a "
                             f"command inside the limits), got {self.v_min}, {self.v_max}")
        for field in ("omega_max", "accel_max", "angular_accel_max"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"LimitProfile {self.name!r}: {field} must be positive, got {value}")

    @property
    def command_low(self) -> np.ndarray:
        """Lower command bound ``[v_min, -omega_max]``, shape (2,)."""
        return np.array([self.v_min, -self.omega_max])

    @property
    def command_high(self) -> np.ndarray:
        """Upper command bound ``[v_max, omega_max]``, shape (2,)."""
        return np.array([self.v_max, self.omega_max])

    @property
    def accel_bounds(self) -> np.ndarray:
        """``[accel_max, angular_accel_max]``, shape (2,)."""
        return np.array([self.accel_max, self.angular_accel_max])

    def clip_command(self, command: np.ndarray) -> np.ndarray:
        """Clip a command ``(..., 2)`` to the velocity bounds."""
        return np.clip(np.asarray(command, dtype=float), self.command_low, self.command_high)

    def ramp(self, current: np.ndarray, target: np.ndarray, dt: float) -> np.ndarray:
        """Move ``current`` velocities toward ``target`` (both ``(..., 2)``) within the acceleration bounds."""
        step = self.accel_bounds * dt
        return current + np.clip(target - current, -step, step)


# Section 5.1.2 (simulation) and 5.2.2 (real robot) velocity limits. The thesis gives no acceleration
# limits; these are well inside a Husky's (3 m/s^2, 6 rad/s^2 in its stock controller) so that the
# 0.1 s control period, not the drive, is what limits how fast a command changes.
SIM_LIMITS = LimitProfile("sim", v_min=0.0, v_max=0.5, omega_max=0.5, accel_max=1.0, angular_accel_max=2.0)
REAL_LIMITS = LimitProfile("real", v_min=0.0, v_max=0.3, omega_max=0.3, accel_max=0.5, angular_accel_max=1.0)
LIMIT_PROFILES = {"sim": SIM_LIMITS, "real": REAL_LIMITS}


def limit_profile(name: str | LimitProfile) -> LimitProfile:
    """The one place limit profiles are resolved: a name (``sim`` or ``real``) or a profile itself."""
    if isinstance(name, LimitProfile):
        return name
    try:
        return LIMIT_PROFILES[name]
    except KeyError:
        raise ValueError(f"unknown limit profile {name!r}; choose one of {sorted(LIMIT_PROFILES)}") from None


PLATE_DEPTH = 0.04
"""How deep a flat bumper plate is, front to back [m]."""
BUMPER_ARC_SEGMENTS = 60
"""Straight pieces of a round bumper's arc in its outline (and the simulation's mesh)."""


@dataclass(frozen=True)
class RobotGeometry:
    """The base's footprint, bumper and mass; by default a Husky with a round front bumper (design.md section 1).

    Args:
        length, width: chassis footprint [m].
        bumper_radius: a round bumper's radius about the robot centre [m].
        bumper_arc: half-angle of a round bumper's usable arc [rad].
        mass: base mass [kg].
        bumper: ``"round"`` (a circular segment about the robot centre) or ``"flat"`` (a plate across the
            footprint's front, ``length / 2`` ahead of the centre).
        plate_width: a flat bumper's width [m].
        name: the robot's name (its spec).

    Robot specs (presets, ``robot:KEY=VALUE``) are in :mod:`mobipush.spec.robots`.
    """

    length: float = 0.99
    width: float = 0.67
    bumper_radius: float = 0.5
    bumper_arc: float = math.radians(35.0)
    mass: float = 50.0
    bumper: str = "round"
    plate_width: float = 0.0
    name: str = "husky"

    def __post_init__(self) -> None:
        if self.bumper not in ("round", "flat"):
            raise ValueError(f"robot bumper={self.bumper!r} must be 'round' or 'flat'")
        for field in ("length", "width", "mass"):
            if not (math.isfinite(getattr(self, field)) and getattr(self, field) > 0):
                raise ValueError(f"robot {field}={getattr(self, field)!r} must be positive")
        if self.bumper == "round":
            if not (math.isfinite(self.bumper_radius) and self.bumper_radius > 0.5 * self.width):
                raise ValueError(f"robot bumper radius={self.bumper_radius!r} must exceed half the width "
                                 f"({0.5 * self.width:g} m): a round bumper spans the chassis")
            if not (0.0 < self.bumper_arc < 0.5 * math.pi):
                raise ValueError(f"robot arc={math.degrees(self.bumper_arc):g} deg must be in (0, 90)")
        elif not (math.isfinite(self.plate_width) and self.plate_width > 0):
            raise ValueError(f"robot bumper plate width={self.plate_width!r} must be positive")
        elif self.length <= 2 * PLATE_DEPTH:
            raise ValueError(f"robot length={self.length!r} leaves no chassis behind a {PLATE_DEPTH} m plate")

    @classmethod
    def from_record(cls, record: dict) -> RobotGeometry:
        """The geometry a manifest or checkpoint recorded (``asdict`` of one; older records lack the bumper's kind,
        plate and name: those were Husky's round bumpers)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in record.items() if k in names})

    @property
    def bumper_reach(self) -> float:
        """How far ahead of the robot centre the bumper's front is, straight ahead [m] (round: its radius)."""
        return self.bumper_radius if self.bumper == "round" else 0.5 * self.length

    @property
    def bumper_width(self) -> float:
        """W_bumper, the usable bumper width [m]: a round bumper's chord ``2 r sin(arc)`` (0.574 m by default),
        a flat one's plate width."""
        if self.bumper == "flat":
            return self.plate_width
        return 2.0 * self.bumper_radius * math.sin(self.bumper_arc)

    @property
    def chassis_length(self) -> float:
        """Length of the chassis box [m]: the footprint's, less a flat bumper's plate."""
        return self.length if self.bumper == "round" else self.length - PLATE_DEPTH

    @property
    def chassis_offset(self) -> float:
        """How far the chassis box centre sits behind the robot centre [m].

        A round bumper's circle (radius 0.5 m) is smaller than the chassis half-diagonal, so a chassis box
        centred on the robot would poke out in front of the bumper at the corners. We move the box back
        until its front corners lie on the bumper circle; the bumper is then the front-most surface
        across the whole chassis width, as on the real robot. Behind a flat plate the box ends where the plate
        begins.
        """
        if self.bumper == "flat":
            return 0.5 * PLATE_DEPTH
        half_w = 0.5 * self.width
        front = math.sqrt(max(self.bumper_radius**2 - half_w**2, 0.0))
        return 0.5 * self.length - front

    @property
    def physical_bumper_arc(self) -> float:
        """Half-angle of a round bumper's physical extent: it spans the chassis width [rad]."""
        return math.asin(min(0.5 * self.width / self.bumper_radius, 1.0))

    def bumper_outline(self) -> np.ndarray:
        """The bumper seen from above, in R, ``(N, 2)``: a round bumper's circular segment (the arc of radius r across
        the chassis width, in :data:`BUMPER_ARC_SEGMENTS` pieces, closed 4 cm behind the arc's ends; the simulation
        collides its convex hull), or a flat plate's rectangle (:data:`PLATE_DEPTH` deep, ``bumper_reach`` ahead)."""
        if self.bumper == "flat":
            front, half = self.bumper_reach, 0.5 * self.plate_width
            return np.array([[front, half], [front - PLATE_DEPTH, half], [front - PLATE_DEPTH, -half], [front, -half]])
        arc = self.physical_bumper_arc
        angles = np.linspace(-arc, arc, BUMPER_ARC_SEGMENTS + 1)
        ring = np.stack([self.bumper_radius * np.cos(angles), self.bumper_radius * np.sin(angles)], axis=1)
        return np.concatenate([ring, [[self.bumper_radius * math.cos(arc) - 0.04, 0.0]]])

    def chassis_outline(self) -> np.ndarray:
        """The chassis box seen from above, in R: its corners ``(4, 2)``, counter-clockwise."""
        front, rear = 0.5 * self.chassis_length - self.chassis_offset, -0.5 * self.chassis_length - self.chassis_offset
        half = 0.5 * self.width
        return np.array([[front, half], [rear, half], [rear, -half], [front, -half]])

    def footprint_points(self) -> tuple[tuple[float, float], ...]:
        """Points of the footprint in R that the corridor's collision term checks [m]: the centre, the bumper's
        front and the chassis' four corners."""
        (front, half), (rear, _), _, (_, minus_half) = self.chassis_outline().tolist()
        return ((0.0, 0.0), (self.bumper_reach, 0.0), (front, half), (front, minus_half), (rear, half),
                (rear, minus_half))

    def plate_overlaps(self, low: float, high: float) -> bool:
        """Whether an object whose footprint spans ``[low, high]`` along R_y reaches into a flat plate's strip
        ``|y| <= plate_width / 2`` (a box whose corner meets the plate's end from the side is beside it, not on it)."""
        half = 0.5 * self.plate_width
        return high >= -half and low <= half

    def on_bumper(self, point_in_robot) -> bool:
        """Whether a contact point ``(x, y)`` in R lies on the usable bumper: within the arc of a round one, within
        the plate's strip ``|y| <= plate_width / 2`` of a flat one."""
        x, y = float(point_in_robot[0]), float(point_in_robot[1])
        if self.bumper == "flat":
            return abs(y) <= 0.5 * self.plate_width
        return abs(math.atan2(y, x)) <= self.bumper_arc


def _unicycle_rhs(pose_theta: Array, v: Array, omega: Array) -> tuple[Array, Array, Array]:
    if isinstance(pose_theta, torch.Tensor):
        return v * torch.cos(pose_theta), v * torch.sin(pose_theta), omega
    return v * np.cos(pose_theta), v * np.sin(pose_theta), omega


def unicycle_rk4(robot: Array, accel: Array, dt: float = CONTROL_PERIOD) -> Array:
    """Eq 3.1 integrated with one classic RK4 step.

    Args:
        robot: ``(..., 5)`` state ``[x, y, theta, v, omega]``.
        accel: ``(..., 2)`` action ``[a, xi]``, linear and angular acceleration held over ``dt``.
        dt: step [s].

    Returns:
        ``(..., 5)`` next state, heading wrapped to (-pi, pi].
    """
    x, y, th, v, w = (robot[..., i] for i in range(5))
    a, xi = accel[..., 0], accel[..., 1]

    def f(th_, v_, w_):
        return (*_unicycle_rhs(th_, v_, w_), a, xi)

    k1 = f(th, v, w)
    k2 = f(th + 0.5 * dt * k1[2], v + 0.5 * dt * k1[3], w + 0.5 * dt * k1[4])
    k3 = f(th + 0.5 * dt * k2[2], v + 0.5 * dt * k2[3], w + 0.5 * dt * k2[4])
    k4 = f(th + dt * k3[2], v + dt * k3[3], w + dt * k3[4])
    state = (x, y, th, v, w)
    nxt = [s + dt / 6.0 * (p + 2 * q + 2 * r + u) for s, p, q, r, u in zip(state, k1, k2, k3, k4)]
    nxt[2] = wrap_angle(nxt[2])
    if isinstance(robot, torch.Tensor):
        return torch.stack(nxt, dim=-1)
    return np.stack(nxt, axis=-1)


def unicycle_velocity_step(robot: Array, command: Array, dt: float = CONTROL_PERIOD) -> Array:
    """One control period with a velocity command ``[v, omega] (..., 2)`` that the base tracks at once.

    This is eq 3.1 with the velocities set to the command for the whole period (the acceleration is an
    impulse at the start), integrated by RK4. It is what the MPPI rollouts use for the robot.

    Returns:
        ``(..., 5)`` next state whose velocities equal ``command``.
    """
    if isinstance(robot, torch.Tensor):
        start = torch.cat([robot[..., 0:3], command], dim=-1)
        zeros = torch.zeros_like(command)
    else:
        start = np.concatenate([robot[..., 0:3], command], axis=-1)
        zeros = np.zeros_like(command)
    return unicycle_rk4(start, zeros, dt)


def unicycle_arc(robot: np.ndarray, v: float, omega: float, t: float) -> np.ndarray:
    """Closed-form pose after driving ``t`` seconds at constant ``v, omega`` from ``robot (5,)``."""
    x, y, th = robot[0], robot[1], robot[2]
    if abs(omega) < 1e-12:
        return np.array([x + v * t * math.cos(th), y + v * t * math.sin(th), wrap_angle(th), v, omega])
    r = v / omega
    th1 = th + omega * t
    return np.array([x + r * (math.sin(th1) - math.sin(th)), y - r * (math.cos(th1) - math.cos(th)),
                     wrap_angle(th1), v, omega])


def unicycle_trajectory(robot0: torch.Tensor, commands: torch.Tensor, dt: float) -> torch.Tensor:
    """RK4 unicycle states after each command, all steps at once: ``(5,)`` (or one start per sequence,
    ``(K, 5)``), ``(K, T, 2)`` -> ``(K, T, 5)``.

    With a constant command over a step, theta advances by ``omega dt`` exactly and RK4's middle stages
    coincide, so ``dx = v dt / 6 (cos th + 4 cos(th + omega dt / 2) + cos(th + omega dt))`` (same for y
    with sine). Equal to repeated :func:`mobipush.spec.robot.unicycle_velocity_step`.
    """
    v, w = commands[..., 0], commands[..., 1]
    if robot0.dim() == 2:  # a start per sequence: (K, 1) columns broadcast over the steps
        robot0 = robot0.T.unsqueeze(-1)
    dtheta = w * dt
    theta_end = robot0[2] + torch.cumsum(dtheta, dim=1)
    theta_start = theta_end - dtheta
    mid = theta_start + 0.5 * dtheta
    scale = v * (dt / 6.0)
    dx = scale * (torch.cos(theta_start) + 4.0 * torch.cos(mid) + torch.cos(theta_end))
    dy = scale * (torch.sin(theta_start) + 4.0 * torch.sin(mid) + torch.sin(theta_end))
    x = robot0[0] + torch.cumsum(dx, dim=1)
    y = robot0[1] + torch.cumsum(dy, dim=1)
    return torch.stack([x, y, wrap_angle(theta_end), v, w], dim=-1)
