"""Collection policies: what drives the robot while data is recorded.

* ``navigation`` (thesis section 3.3.1): MPPI drives the robot, not the object, to the origin; the
  object rides on the bumper until it slides off.
* ``random``: smooth random commands, coloured (Ornstein-Uhlenbeck) noise inside the limits.
* ``controller:NAME``: a pushing controller from the registry below, pushing to a random goal (for
  iterative collect-train-collect loops). Controllers register themselves with
  :func:`register_controller`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from mobipush.control import MPPIConfig, RobotNavigation
from mobipush.errors import InputError
from mobipush.robot import LimitProfile
from mobipush.world import PushState


class PolicyError(InputError):
    """An unknown policy name or a bad policy parameter."""


class CollectionPolicy(Protocol):
    def reset(self, state: PushState, seed: int) -> None: ...

    def act(self, state: PushState) -> np.ndarray: ...

    def done(self, state: PushState) -> bool:
        """Whether the policy has finished (e.g. reached its goal)."""
        ...


class NavigationPolicy:
    """MPPI navigation of the robot to ``goal`` (the origin in the thesis)."""

    def __init__(self, limits: LimitProfile, goal=(0.0, 0.0), samples: int = 150, tolerance: float = 0.1):
        self.limits = limits
        self.goal = np.asarray(goal, dtype=float)
        self.samples = samples
        self.tolerance = tolerance
        self._ctrl = None

    def reset(self, state: PushState, seed: int) -> None:
        config = MPPIConfig(samples=self.samples, horizon=20, noise_sigma=(0.2, 0.5), temperature=0.5, seed=seed)
        self._ctrl = RobotNavigation(self.goal).controller(config, self.limits)

    def act(self, state: PushState) -> np.ndarray:
        return self._ctrl.command(state.robot)

    def done(self, state: PushState) -> bool:
        return float(np.hypot(*(state.robot[0:2] - self.goal))) < self.tolerance


class SmoothRandomPolicy:
    """Coloured noise commands: an OU process per command dimension, mapped into the limits.

    Args:
        limits: velocity bounds.
        correlation_time: [s] of the noise.
        forward_bias: mean of v as a fraction of the range (the bumper only pushes forward).
    """

    def __init__(self, limits: LimitProfile, correlation_time: float = 1.0, forward_bias: float = 0.6,
                 dt: float = 0.1):
        if not (correlation_time > 0 and 0 <= forward_bias <= 1):
            raise PolicyError("random policy: correlation_time must be > 0 and forward_bias in [0, 1]")
        self.limits = limits
        self.decay = math.exp(-dt / correlation_time)
        self.forward_bias = forward_bias
        self._rng = np.random.default_rng(0)
        self._z = np.zeros(2)

    def reset(self, state: PushState, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._z = self._rng.normal(size=2)

    def act(self, state: PushState) -> np.ndarray:
        self._z = self.decay * self._z + math.sqrt(1 - self.decay**2) * self._rng.normal(size=2)
        lim = self.limits
        v_mid = lim.v_min + self.forward_bias * (lim.v_max - lim.v_min)
        v = v_mid + 0.5 * (lim.v_max - lim.v_min) * self._z[0]
        omega = 0.7 * lim.omega_max * self._z[1]
        return lim.clip_command([v, omega])

    def done(self, state: PushState) -> bool:
        return False


ControllerFactory = Callable[[LimitProfile], object]
_CONTROLLERS: dict[str, ControllerFactory] = {}


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Make ``controller:NAME`` available to collection. ``factory(limits)`` returns an object with
    ``act(state, goal) -> command``; it is reset per episode by building a new one."""
    _CONTROLLERS[name] = factory


class ControllerPolicy:
    """Push to a random goal in front of the object with a registered pushing controller."""

    def __init__(self, name: str, limits: LimitProfile, goal_distance=(2.0, 4.0)):
        if name not in _CONTROLLERS:
            known = ", ".join(sorted(_CONTROLLERS)) or "none registered yet"
            raise PolicyError(f"unknown controller {name!r} for --policy controller:NAME (available: {known})")
        self.name, self.limits, self.goal_distance = name, limits, goal_distance
        self._ctrl = None
        self.goal = np.zeros(2)

    def reset(self, state: PushState, seed: int) -> None:
        rng = np.random.default_rng(seed)
        dist = rng.uniform(*self.goal_distance)
        heading = state.object[2] + rng.uniform(-0.6, 0.6)
        self.goal = state.object[0:2] + dist * np.array([math.cos(heading), math.sin(heading)])
        self._ctrl = _CONTROLLERS[self.name](self.limits)

    def act(self, state: PushState) -> np.ndarray:
        return np.asarray(self._ctrl.act(state, goal=self.goal), dtype=float)

    def done(self, state: PushState) -> bool:
        return float(np.hypot(*(state.object[0:2] - self.goal))) < 0.05


def _shipped_mppi(limits: LimitProfile):
    """The learning-based MPPI with the shipped model (K = 256 to keep collection quick)."""
    from mobipush.experiments.controllers import make_controller

    return make_controller("mppi", samples=256, limits=limits.name)


register_controller("mppi", _shipped_mppi)

POLICIES = ("navigation", "random", "controller:NAME")


def make_policy(name: str, limits: LimitProfile) -> CollectionPolicy:
    """Build a policy from its ``--policy`` name."""
    if name == "navigation":
        return NavigationPolicy(limits)
    if name == "random":
        return SmoothRandomPolicy(limits)
    if name.startswith("controller:"):
        return ControllerPolicy(name.partition(":")[2], limits)
    raise PolicyError(f"unknown policy {name!r}; choose one of {', '.join(POLICIES)}")
