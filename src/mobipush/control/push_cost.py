"""The pushing cost of thesis eq 4.8-4.15, over whole batches of rollouts.

Works on any leading dimensions of the rollout state of :mod:`mobipush.control.push_dynamics`
(``(K, T, 14)`` inside the engine, ``(K, 14)`` per step), so one implementation serves our engine and
step-wise MPPI libraries alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from mobipush.control.push_dynamics import OBJECT, PREVIOUS_XY, ROBOT, VARIANCE
from mobipush.errors import InputError
from mobipush.geometry import point_in_frame, wrap_angle


@dataclass(frozen=True)
class PushCostWeights:
    """The weights C1..C8 of eq 4.9-4.15 and the penalty geometry.

    The defaults are tuned on the six thesis goals (README, "Tuning the controller"). The thesis does not
    publish its weights. C1 = 0: pushing fast is wanted, the progress terms (``c_distance``, C8) reward
    it; the penalties C5-C7 are moderate so that a start that already violates them (Table 4.2 allows the
    object 0.45 m to the side of the robot) does not drown the goal-directed terms.

    Args:
        c1_velocity: C1 on v^2 (eq 4.9).
        c2_turn_rate: C2 on omega^2 (eq 4.9).
        c3_variance: C3 on the predicted position variance [1/m^2] (eq 4.10).
        c4_angle: C4 on |theta_o - angle to goal| (eq 4.11).
        c5_overshoot: C5, moving away from the goal within ``overshoot_radius`` (eq 4.12).
        c6_off_bumper: C6, object centre beyond half the bumper width in R (eq 4.13).
        c7_relative_angle: C7, |theta_r - theta_o| beyond ``max_relative_angle`` (eq 4.14).
        c8_terminal: C8 on the final goal distance (eq 4.15).
        c_distance: per step, on the goal distance (not in the thesis; 0 turns it off). It rewards
            getting closer early in the horizon, not only at its end.
        overshoot_radius: [m], 1.0 in the thesis.
        bumper_half_width: [m], W_husky / 2 of eq 4.13 (half the robot's width, 0.335 m).
        max_relative_angle: [rad], 35 deg.
        angle_fade_radius: [m], inside it the C4 term fades linearly to 0 at the goal (0: never; not in
            the thesis). Near the goal the box's heading no longer matters, and a full C4 there makes the
            controller turn a box that is 0.2 m from the goal in place for seconds instead of pushing it.
        c_centre: per step, on ``(y / bumper_half_width)^2``, the object centre's lateral offset ``y`` in R
            (not in the thesis; 0, the round bumper's, leaves the term out). Eq 4.13 penalises only an object
            already off the bumper; a flat plate turns a box only while the box sits near its middle, so this
            term keeps it there, where the step of C6 says nothing until it is too late.
    """

    c1_velocity: float = 0.0
    c2_turn_rate: float = 0.5
    c3_variance: float = 1.0e3
    c4_angle: float = 20.0
    c5_overshoot: float = 5.0
    c6_off_bumper: float = 20.0
    c7_relative_angle: float = 20.0
    c8_terminal: float = 20.0
    c_distance: float = 10.0
    overshoot_radius: float = 1.0
    bumper_half_width: float = 0.335
    max_relative_angle: float = math.radians(35.0)
    angle_fade_radius: float = 1.0
    c_centre: float = 0.0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"push cost weight {name}={value} must be finite and >= 0")


HEADINGS = ("face", "line")
"""What the angle terms (C4, C7; C11 between obstacles) take as the object's heading (:class:`PushCost`)."""


class PushCost:
    """Running cost ``q`` (eq 4.8) and terminal cost ``phi`` (eq 4.15) for a goal.

    Args:
        goal: ``(x, y)`` of the object goal in W.
        weights: :class:`PushCostWeights`.
        heading: the object heading of the angle terms: ``face``, the object's own angle (a box pushed on
            its face, the thesis's eq 4.11 and 4.14), or ``line``, the direction from the robot to the object
            centre (a cylinder: its own angle is how far it has rolled, which says nothing about where a push
            sends it).
    """

    def __init__(self, goal, weights: PushCostWeights | None = None, heading: str = "face"):
        if heading not in HEADINGS:
            raise InputError(f"push cost heading={heading!r}: choose one of {', '.join(HEADINGS)}")
        self.heading = heading
        self.weights = weights or PushCostWeights()
        self.goal = np.full(2, np.nan)
        self._goal_t: torch.Tensor | None = None
        self.set_goal(goal)

    def set_goal(self, goal) -> None:
        """Change the goal ``(x, y)`` (the controller calls this each step)."""
        goal = np.asarray(goal, dtype=float)
        if goal.shape != (2,) or not np.all(np.isfinite(goal)):
            raise InputError(f"push goal must be two finite numbers, got {np.asarray(goal).tolist()}")
        if not np.array_equal(goal, self.goal):
            self.goal = goal
            self._goal_t = None

    def _goal(self, like: torch.Tensor) -> torch.Tensor:
        if self._goal_t is None or self._goal_t.dtype != like.dtype or self._goal_t.device != like.device:
            self._goal_t = torch.as_tensor(self.goal, dtype=like.dtype, device=like.device)
        return self._goal_t

    def object_heading(self, states: torch.Tensor) -> torch.Tensor:
        """The object heading of the angle terms, shaped like ``states[..., 0]`` (see ``heading``)."""
        obj = states[..., OBJECT]
        if self.heading == "face":
            return obj[..., 2]
        line = obj[..., 0:2] - states[..., ROBOT][..., 0:2]
        return torch.atan2(line[..., 1], line[..., 0])

    def terms(self, states: torch.Tensor, actions: torch.Tensor) -> dict[str, torch.Tensor]:
        """Each term of eq 4.8 separately, shaped like ``states[..., 0]`` (for tests and plots)."""
        w = self.weights
        robot, obj = states[..., ROBOT], states[..., OBJECT]
        goal = self._goal(states)
        to_goal = goal - obj[..., 0:2]
        dist = torch.linalg.vector_norm(to_goal, dim=-1)
        prev_dist = torch.linalg.vector_norm(goal - states[..., PREVIOUS_XY], dim=-1)
        obj_in_robot = point_in_frame(obj[..., 0:2], robot[..., 0:2], robot[..., 2])
        heading = self.object_heading(states)
        relative = wrap_angle(robot[..., 2] - heading)
        zero = torch.zeros_like(dist)
        goal_terms = self._goal_terms(states, to_goal, dist, heading)
        if w.c_centre > 0:  # only when asked for: a zero term would still cost time (and NaN stays NaN)
            goal_terms["centre"] = w.c_centre * (obj_in_robot[..., 1] / max(w.bumper_half_width, 1e-6)) ** 2
        return {
            "distance": goal_terms.pop("distance"),
            "velocity": w.c1_velocity * actions[..., 0] ** 2 + w.c2_turn_rate * actions[..., 1] ** 2,
            "variance": w.c3_variance * states[..., VARIANCE],
            "angle": goal_terms.pop("angle"),
            "overshoot": torch.where((dist > prev_dist) & (dist < w.overshoot_radius), zero + w.c5_overshoot, zero),
            "off_bumper": torch.where(obj_in_robot[..., 1].abs() > w.bumper_half_width, zero + w.c6_off_bumper, zero),
            "relative_angle": torch.where(relative.abs() > w.max_relative_angle, zero + w.c7_relative_angle, zero),
            **goal_terms,
        }

    def _goal_terms(self, states: torch.Tensor, to_goal: torch.Tensor, dist: torch.Tensor,
                    heading: torch.Tensor) -> dict[str, torch.Tensor]:
        """The terms that depend on where the goal is and how to get there: ``distance`` (eq 4.8's straight
        line) and ``angle`` (C4, eq 4.11). A cost between obstacles replaces them and adds its own (they come
        after eq 4.12-4.14's terms); ``heading`` is :meth:`object_heading`'s."""
        w = self.weights
        angle_to_goal = torch.atan2(to_goal[..., 1], to_goal[..., 0])
        angle = w.c4_angle * wrap_angle(heading - angle_to_goal).abs() * self._angle_fade(dist)
        return {"distance": w.c_distance * dist, "angle": angle}

    def _angle_fade(self, dist: torch.Tensor) -> torch.Tensor | float:
        """Weight of the angle term: 1 far from the goal, falling linearly to 0 at it inside
        ``angle_fade_radius`` (the direction to a goal the object is on is meaningless)."""
        radius = self.weights.angle_fade_radius
        return (dist / radius).clamp(max=1.0) if radius > 0 else 1.0

    def running_cost(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Eq 4.8 per step: ``(..., 14)``, ``(..., 2)`` -> ``(...)``."""
        return sum(self.terms(states, actions).values())

    def terminal_cost(self, final_states: torch.Tensor) -> torch.Tensor:
        """Eq 4.15: ``(..., 14)`` -> ``(...)``."""
        dist = torch.linalg.vector_norm(self._goal(final_states) - final_states[..., OBJECT][..., 0:2], dim=-1)
        return self.weights.c8_terminal * dist
