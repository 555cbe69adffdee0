"""Robot-only MPPI: drive the unicycle of eq 3.1 to a pose (used by data collection, section 3.3.1)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from mobipush.control.mppi import MPPI, MPPIConfig
from mobipush.control.shell import ControllerShell, limits_record
from mobipush.core.state import CONTROL_PERIOD, PushState
from mobipush.geometry import wrap_angle
from mobipush.spec.robot import SIM_LIMITS, LimitProfile, unicycle_trajectory

NAVIGATION_MPPI = MPPIConfig(samples=150, horizon=20, temperature=0.5, noise_sigma=(0.2, 0.5), smoothing_window=0)
"""The engine settings of robot navigation (data collection, section 3.3.1): 150 samples, no smoothing."""


@dataclass(frozen=True)
class NavigationWeights:
    """Weights of the navigation cost.

    Args:
        position: per step, on the distance to the goal position [1/m].
        heading: per step, on the heading error once within ``heading_radius`` [1/rad].
        heading_radius: the heading term applies inside this distance [m].
        terminal: on the final distance [1/m].
        turn_rate: per step, on omega^2.
    """

    position: float = 2.0
    heading: float = 1.0
    heading_radius: float = 0.5
    terminal: float = 20.0
    turn_rate: float = 0.05


class UnicycleRollout:
    """The unicycle of eq 3.1 as an MPPI rollout model: all K x T steps in closed form at once."""

    def __init__(self, dt: float = CONTROL_PERIOD):
        self.dt = dt

    def rollout(self, x0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``x0 (5,)``, ``actions (K, T, 2)`` -> ``(K, T, 5)``."""
        return unicycle_trajectory(x0, actions, self.dt)


class RobotNavigation:
    """Running and terminal costs that drive the robot state ``[x, y, theta, v, omega]`` to a goal pose.

    Args:
        goal: ``(x, y)`` or ``(x, y, theta)``; without theta the heading is free.
        weights: :class:`NavigationWeights`.
    """

    def __init__(self, goal, weights: NavigationWeights | None = None):
        goal = np.asarray(goal, dtype=float)
        if goal.shape not in ((2,), (3,)) or not np.all(np.isfinite(goal)):
            raise ValueError(f"navigation goal must be (x, y) or (x, y, theta), got {goal.tolist()}")
        self.goal = goal
        self.weights = weights or NavigationWeights()

    def _distance(self, states: torch.Tensor) -> torch.Tensor:
        g = torch.as_tensor(self.goal[0:2], dtype=states.dtype, device=states.device)
        return torch.linalg.vector_norm(states[..., 0:2] - g, dim=-1)

    def running_cost(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``(K, T, 5)``, ``(K, T, 2)`` -> ``(K, T)``."""
        w = self.weights
        dist = self._distance(states)
        cost = w.position * dist + w.turn_rate * actions[..., 1] ** 2
        if self.goal.shape == (3,):
            err = wrap_angle(states[..., 2] - float(self.goal[2])).abs()
            cost = cost + w.heading * err * (dist < w.heading_radius)
        return cost

    def terminal_cost(self, final_states: torch.Tensor) -> torch.Tensor:
        """``(K, 5)`` -> ``(K,)``."""
        return self.weights.terminal * self._distance(final_states)

    def controller(self, config: MPPIConfig | None = None, limits: LimitProfile = SIM_LIMITS) -> MPPI:
        """An :class:`MPPI` over the unicycle with these costs and the profile's command bounds."""
        config = config or NAVIGATION_MPPI
        return MPPI(UnicycleRollout(), self.running_cost, self.terminal_cost,
                    limits.command_low, limits.command_high, config)


class NavigationController(ControllerShell):
    """Drive the *robot* (not the object) to the goal with MPPI: the thesis's collection policy (section
    3.3.1), which pushes the object along until it slides off the bumper. A :class:`~mobipush.core.Controller`.

    ``diagnostics.done`` is set once the robot is within ``tolerance`` of the goal.

    Args:
        limits: command bounds (a profile or its name).
        config: MPPI settings (:data:`NAVIGATION_MPPI`); its seed is the sampler's until ``reset(seed)``.
        tolerance: [m].
    """

    def __init__(self, limits: str | LimitProfile = "sim", config: MPPIConfig = NAVIGATION_MPPI,
                 tolerance: float = 0.1):
        super().__init__(limits)
        self.tolerance = tolerance
        self.costs = RobotNavigation((0.0, 0.0))
        self.engine = self.costs.controller(config, self.limits)

    def settings(self) -> dict:
        return {"navigation": asdict(self.engine.config) | {"limits": limits_record(self.limits_spec)}}

    def restart(self, seed: int | None = None) -> None:
        self.engine.reset(seed)

    def decide(self, state: PushState, robot: np.ndarray, obj: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """MPPI's command towards the goal for the robot; ``done`` once it is within ``tolerance``."""
        self.costs.goal = goal
        self.diagnostics.done = float(np.hypot(*(robot[0:2] - goal))) < self.tolerance
        return self.engine.command(robot)
