"""What a world is made of: object, friction variability, obstacles, limits, sensor noise and seed."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import cast

import numpy as np

from mobipush.core.state import CONTROL_PERIOD
from mobipush.errors import InputError
from mobipush.faults.config import FaultConfig
from mobipush.faults.noise import PoseNoise
from mobipush.spec.objects import ObjectSpec, parse_object_spec
from mobipush.spec.robot import LimitProfile, RobotGeometry, limit_profile
from mobipush.spec.robots import RobotSpec, parse_robot_spec
from mobipush.spec.scenes import Obstacle  # noqa: F401  (re-exported: defined without the simulator)


class ScenarioError(InputError):
    """A Scenario value out of range; the message names it."""


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ScenarioError(message)


@dataclass(frozen=True)
class FrictionVariability:
    """How the object-floor friction varies: the stochasticity the dynamics models learn.

    The friction coefficient is ``mu = nominal * (1 + e + d(t))`` where ``e ~ N(0, episode_spread^2)``
    is drawn once per episode and ``d(t)`` is an Ornstein-Uhlenbeck process with stationary standard
    deviation ``drift_std`` and correlation time ``drift_timescale`` (a floor whose grip changes
    slowly as the object slides over it). The factor is clipped to ``[1 - max_deviation,
    1 + max_deviation]``.

    Args:
        episode_spread: relative std of the per-episode draw.
        drift_std: relative stationary std of the within-episode drift.
        drift_timescale: correlation time of the drift [s].
        max_deviation: bound on the total relative deviation.
    """

    episode_spread: float = 0.15
    drift_std: float = 0.10
    drift_timescale: float = 3.0
    max_deviation: float = 0.6

    def __post_init__(self) -> None:
        for name in ("episode_spread", "drift_std"):
            value = getattr(self, name)
            _require(math.isfinite(value) and 0.0 <= value <= 1.0, f"friction {name}={value} outside [0, 1]")
        _require(math.isfinite(self.drift_timescale) and self.drift_timescale > 0,
                 f"friction drift_timescale={self.drift_timescale} must be positive")
        _require(math.isfinite(self.max_deviation) and 0.0 <= self.max_deviation < 1.0,
                 f"friction max_deviation={self.max_deviation} outside [0, 1)")

    @classmethod
    def none(cls) -> FrictionVariability:
        """No variability: the nominal friction throughout (for tests)."""
        return cls(episode_spread=0.0, drift_std=0.0)

    @property
    def is_constant(self) -> bool:
        return self.episode_spread == 0.0 and self.drift_std == 0.0


class FrictionProcess:
    """A seeded realisation of :class:`FrictionVariability` for one episode."""

    def __init__(self, nominal: float, variability: FrictionVariability, rng: np.random.Generator):
        self._nominal = nominal
        self._var = variability
        self._rng = rng
        self._episode = rng.normal(0.0, variability.episode_spread) if variability.episode_spread else 0.0
        self._drift = rng.normal(0.0, variability.drift_std) if variability.drift_std else 0.0

    @property
    def value(self) -> float:
        """Current friction coefficient."""
        dev = float(np.clip(self._episode + self._drift, -self._var.max_deviation, self._var.max_deviation))
        return self._nominal * (1.0 + dev)

    def advance(self, dt: float) -> float:
        """Advance the drift by ``dt`` seconds (exact OU discretisation) and return the new value."""
        if self._var.drift_std:
            decay = math.exp(-dt / self._var.drift_timescale)
            noise_std = self._var.drift_std * math.sqrt(1.0 - decay**2)
            self._drift = decay * self._drift + self._rng.normal(0.0, noise_std)
        return self.value


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a simulated pushing world.

    Args:
        obj: object spec string or :class:`ObjectSpec` (see :mod:`mobipush.spec.objects`).
        seed: fixes friction draws and pose noise; episodes are reproducible from it.
        friction: friction variability; ``FrictionVariability.none()`` for a deterministic floor.
        obstacles: static rectangular obstacles.
        limits: ``"sim"``, ``"real"`` (that profile of the robot) or a :class:`LimitProfile`.
        pose_noise: noise on returned poses, or ``None`` (default) for exact poses.
        bumper_friction: friction between bumper and object.
        robot: a robot spec (``husky``, ``jackal``, ``robot:...``; see :mod:`mobipush.spec.robots`), a
            :class:`~mobipush.spec.robots.RobotSpec` or a :class:`RobotGeometry` (the Husky's limit profiles); kept as its
            geometry.
        timestep: MuJoCo physics step [s]; must divide the 0.1 s control period.
        faults: faults of a real lab (:mod:`mobipush.faults`). The world applies the physical ones (mass,
            friction, a friction patch, a shove); the sensing ones act in the episode loop.
    """

    obj: str | ObjectSpec = "box"
    seed: int = 0
    friction: FrictionVariability = field(default_factory=FrictionVariability)
    obstacles: tuple[Obstacle, ...] = ()
    limits: str | LimitProfile = "sim"
    pose_noise: PoseNoise | None = None
    bumper_friction: float = 0.2
    robot: RobotGeometry | RobotSpec | str = field(default_factory=RobotGeometry)
    timestep: float = 0.004
    faults: FaultConfig | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "obj", parse_object_spec(self.obj))
        robot = self.robot if isinstance(self.robot, RobotGeometry) else parse_robot_spec(self.robot)
        if isinstance(self.limits, str):
            try:
                limits = robot.limits(self.limits) if isinstance(robot, RobotSpec) else limit_profile(self.limits)
            except (ValueError, InputError) as err:
                raise ScenarioError(str(err)) from None
            object.__setattr__(self, "limits", limits)
        object.__setattr__(self, "robot", robot.geometry if isinstance(robot, RobotSpec) else robot)
        _require(isinstance(self.seed, (int, np.integer)) and not isinstance(self.seed, bool) and self.seed >= 0,
                 f"scenario seed={self.seed!r} must be a non-negative integer")
        _require(isinstance(self.friction, FrictionVariability), "scenario friction must be a FrictionVariability")
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        _require(all(isinstance(o, Obstacle) for o in self.obstacles), "scenario obstacles must be Obstacle objects")
        _require(math.isfinite(self.bumper_friction) and 0 < self.bumper_friction <= 2,
                 f"scenario bumper_friction={self.bumper_friction} outside (0, 2]")
        _require(self.faults is None or isinstance(self.faults, FaultConfig),
                 "scenario faults must be a FaultConfig (mobipush.faults) or None")
        steps = CONTROL_PERIOD / self.timestep if self.timestep > 0 else 0.0
        _require(math.isfinite(self.timestep) and 1e-4 <= self.timestep <= 0.01 and abs(steps - round(steps)) < 1e-6,
                 f"scenario timestep={self.timestep} must be in [1e-4, 0.01] and divide 0.1 s")

    @property
    def object_spec(self) -> ObjectSpec:
        return cast(ObjectSpec, self.obj)  # normalised in __post_init__

    @property
    def physical_spec(self) -> ObjectSpec:
        """The object as the world simulates it: :attr:`object_spec` with the ``mass`` and ``friction`` faults
        applied (a controller built for :attr:`object_spec` is not told)."""
        spec, faults = self.object_spec, self.faults
        if faults is None or (faults.mass is None and faults.friction is None):
            return spec
        try:
            return replace(spec, mass=spec.mass * (faults.mass or 1.0), friction=spec.friction * (faults.friction or 1.0))
        except InputError as err:
            raise ScenarioError(f"faults mass/friction give an object out of range: {err}") from None

    @property
    def limit_profile(self) -> LimitProfile:
        return cast(LimitProfile, self.limits)
