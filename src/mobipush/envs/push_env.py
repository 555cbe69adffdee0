"""``mobipush/Push-v0``: the pushing task of thesis section 4.2.2 as a Gymnasium environment."""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mobipush.core.episode import THESIS_GOALS, ContactLossTimer
from mobipush.core.state import PushState, sample_initial_condition
from mobipush.observation import (
    OBSERVATION_BOUND,
    OBSERVATION_SIZE,
    acceleration_command,
    push_observation,
    velocity_command,
)
from mobipush.world import Scenario, World

MAX_EPISODE_STEPS = 120


@dataclass(frozen=True)
class PushEnvConfig:
    """Settings of :class:`PushEnv` (thesis values as defaults).

    Args:
        goals: goals drawn uniformly per episode; ignored when ``goal_region`` is set.
        goal_region: ``(x_min, x_max, y_min, y_max)`` to draw goals uniformly from instead.
        goal_tolerance: success radius [m] (0.1 m in eq 4.32).
        action_type: ``"acceleration"`` (thesis) or ``"velocity"``.
        workspace: ``(x_min, x_max, y_min, y_max)`` outside which an episode ends [m].
        contact_loss_time: contact may be lost this long before the episode ends [s].
        goal_reward, workspace_penalty, contact_penalty, timeout_penalty: eq 4.32-4.33.
    """

    goals: tuple[tuple[float, float], ...] = THESIS_GOALS
    goal_region: tuple[float, float, float, float] | None = None
    goal_tolerance: float = 0.1
    action_type: str = "acceleration"
    workspace: tuple[float, float, float, float] = (-2.0, 7.5, -3.5, 3.5)
    contact_loss_time: float = 0.5
    goal_reward: float = 500.0
    workspace_penalty: float = -50.0
    contact_penalty: float = -150.0
    timeout_penalty: float = -150.0
    max_steps: int = field(default=MAX_EPISODE_STEPS)

    def __post_init__(self) -> None:
        if self.action_type not in ("acceleration", "velocity"):
            raise ValueError(f"action_type must be 'acceleration' or 'velocity', got {self.action_type!r}")
        if not self.goals and self.goal_region is None:
            raise ValueError("goals must not be empty when goal_region is None")
        if self.goal_tolerance <= 0:
            raise ValueError(f"goal_tolerance must be positive, got {self.goal_tolerance}")
        x0, x1, y0, y1 = self.workspace
        if not (x0 < 0 < x1 and y0 < 0 < y1):
            raise ValueError(f"workspace {self.workspace} must contain the origin")


def observation(state: PushState, previous_command: np.ndarray, start_distance: float) -> np.ndarray:
    """Table 4.1 for a :class:`PushState` (see :func:`mobipush.observation.push_observation`)."""
    return push_observation(state.robot, state.object, state.goal, previous_command, start_distance)


class PushEnv(gym.Env):
    """Push the object to a goal with the robot's bumper (thesis section 4.2.2).

    Observation: Table 4.1 (16 values, object frame). Action in [-1, 1]^2: linear and angular
    accelerations scaled by the limit profile's acceleration bounds (or velocities, with
    ``action_type="velocity"``); velocities are clipped to the bounds. Reward: eq 4.32-4.34.
    Termination on reaching the goal, losing contact for ``contact_loss_time`` or leaving the workspace;
    truncation after 120 steps (``max_episode_steps`` of the registration).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, scenario: Scenario | None = None, config: PushEnvConfig | None = None,
                 render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.scenario = scenario if scenario is not None else Scenario()
        self.config = config if config is not None else PushEnvConfig()
        self.render_mode = render_mode
        self.world = World(self.scenario)
        self.limits = self.world.limits
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        bound = OBSERVATION_BOUND
        self.observation_space = spaces.Box(-bound, bound, shape=(OBSERVATION_SIZE,), dtype=np.float32)
        self._renderer = None
        self._command = np.zeros(2)
        self._start_distance = 1.0
        self._contact = ContactLossTimer(self.config.contact_loss_time, self.world.control_dt)
        self._steps = 0
        self._state: PushState | None = None

    def _draw_goal(self) -> np.ndarray:
        if self.config.goal_region is not None:
            x0, x1, y0, y1 = self.config.goal_region
            return np.array([self.np_random.uniform(x0, x1), self.np_random.uniform(y0, y1)])
        return np.array(self.config.goals[int(self.np_random.integers(len(self.config.goals)))], dtype=float)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``options`` may fix ``"goal"`` (x, y) and ``"initial_condition"``
        (an :class:`~mobipush.world.InitialCondition`); otherwise both are drawn from ``np_random``."""
        super().reset(seed=seed)
        goal = np.asarray(options["goal"], dtype=float) if options and "goal" in options else self._draw_goal()
        init = sample_initial_condition(self.np_random, self.world.spec.face_length)
        if options and "initial_condition" in options:
            init = options["initial_condition"]
        self._state = self.world.reset(goal=tuple(goal), robot_angle=init.robot_angle,
                                       object_angle=init.object_angle, contact_offset=init.contact_offset,
                                       seed=int(self.np_random.integers(2**31)))
        self._command = np.zeros(2)
        self._start_distance = float(np.linalg.norm(goal - self._state.object[0:2]))
        self._contact.clear()
        self._steps = 0
        return self._observe(), self._info()

    def _observe(self) -> np.ndarray:
        return observation(self.state, self._command, self._start_distance)

    @property
    def state(self) -> PushState:
        if self._state is None:
            raise RuntimeError("reset() the environment first")
        return self._state

    def _info(self) -> dict:
        dist = float(np.linalg.norm(self.state.goal - self.state.object[0:2]))
        return {"distance": dist, "is_success": dist < self.config.goal_tolerance, "command": self._command.copy()}

    def action_to_command(self, action: np.ndarray) -> np.ndarray:
        """Map an action in [-1, 1]^2 to a velocity command inside the limits."""
        if self.config.action_type == "velocity":
            return velocity_command(action, self.limits)
        return acceleration_command(self._command, action, self.limits, self.world.control_dt)

    def step(self, action):
        self._command = self.action_to_command(action)
        self._state = self.world.step(self._command)
        self._steps += 1
        cfg, state = self.config, self.state
        dist = float(np.linalg.norm(state.goal - state.object[0:2]))
        reached = dist < cfg.goal_tolerance
        lost = self._contact.update(state.in_contact)
        outside = not (_inside(state.object[0:2], cfg.workspace) and _inside(state.robot[0:2], cfg.workspace))
        reward = cfg.goal_reward if reached else -min(dist / self._start_distance, 1.0)
        if outside:
            reward += cfg.workspace_penalty
        if lost:
            reward += cfg.contact_penalty
        if self._steps >= cfg.max_steps and not reached:
            reward += cfg.timeout_penalty
        terminated = bool(reached or lost or outside)
        truncated = bool(self._steps >= cfg.max_steps and not terminated)
        info = self._info()
        info["stop_reason"] = "reached" if reached else "contact_lost" if lost else "outside" if outside else None
        return self._observe(), float(reward), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from mobipush.world.render import TopDownRenderer

            self._renderer = TopDownRenderer(self.world)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _inside(point: np.ndarray, box: tuple[float, float, float, float]) -> bool:
    return box[0] <= point[0] <= box[1] and box[2] <= point[1] <= box[3]
