"""The pushing cost's terms as named critics (thesis eq 4.8-4.15), each with a weight and a switch.

A :class:`~mobipush.control.push_cost.PushCost` is a list of running critics (summed per step, eq 4.8) and a
list of terminal critics (eq 4.15). Each critic turns a :class:`RolloutView` of a batch of rollouts into its
*weighted* cost, shaped like ``states[..., 0]``; the view computes what several critics share (the goal
distance, the object in the robot's frame, the object's heading) once. Pushing between obstacles swaps two
critics and adds its own (:func:`mobipush.control.corridor_cost.corridor_cost`); an ablation or a tuning run
switches a critic off or changes its weight by name (:data:`WEIGHT_FIELDS`).

A critic whose weight is 0 or that is switched off is left out of the sum (it would add exact zeros and
cost time), so a cost with a term off is bit for bit the cost without it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import torch

from mobipush.control.pose_goal import PoseGuide
from mobipush.control.push_dynamics import OBJECT, PREVIOUS_XY, ROBOT, VARIANCE
from mobipush.geometry import point_in_frame, wrap_angle

HEADINGS = ("face", "line")
"""What the angle critics (C4, C7; C11 between obstacles) take as the object's heading (:class:`RolloutView`)."""

WEIGHT_FIELDS: dict[str, str] = {
    "distance": "c_distance", "speed": "c1_velocity", "turn_rate": "c2_turn_rate", "variance": "c3_variance",
    "angle": "c4_angle", "overshoot": "c5_overshoot", "off_bumper": "c6_off_bumper",
    "relative_angle": "c7_relative_angle", "centre": "c_centre", "lead": "c_lead", "terminal": "c8_terminal",
    "heading": "c_heading",
}
"""Each free-space critic's name and the :class:`~mobipush.control.push_cost.PushCostWeights` field that holds its
weight."""

CORRIDOR_WEIGHT_FIELDS: dict[str, str] = {
    "distance": "path_distance", "terminal": "path_terminal", "robot_corridor": "c9_robot_corridor",
    "object_corridor": "c10_object_corridor", "collision": "collision", "inflation": "inflation",
}
"""Between obstacles (:mod:`mobipush.control.corridor_cost`): each critic the corridor swaps in or adds and the
:class:`~mobipush.control.corridor_cost.CorridorWeights` field of its weight; its ``angle`` (C11) takes its weights
from the corridor's fields (``c11_path_angle``, ``c11_open_space``) and a scale of 1."""

CRITIC_NAMES: tuple[str, ...] = tuple(dict.fromkeys([*WEIGHT_FIELDS, *CORRIDOR_WEIGHT_FIELDS]))
"""Every critic's name, free space's and the corridor's."""


class RolloutView:
    """A batch of rollout states ``(..., 14)`` and commands ``(..., 2)`` with the quantities critics share,
    each computed on first use.

    Args:
        states: rollout states (:mod:`mobipush.control.push_dynamics`'s layout), any leading dimensions.
        actions: the commands ``(v, omega)`` that led to them, same leading dimensions (None for terminal states).
        goal: the object goal's position ``(2,)`` on the states' device and dtype.
        heading: ``face`` (the object's own angle, a box) or ``line`` (the robot-to-object direction, a cylinder).
        guide: a pose goal's :class:`~mobipush.control.pose_goal.PoseGuide` (None for a point goal).
        guide_distance: with a guide, :attr:`distance` is the distance to go along it (else the straight one).
    """

    def __init__(self, states: torch.Tensor, actions: torch.Tensor | None, goal: torch.Tensor, heading: str = "face",
                 guide: PoseGuide | None = None, guide_distance: bool = True):
        self.states, self.actions, self.goal, self.heading_mode = states, actions, goal, heading
        self.guide = guide
        self._along = guide if guide_distance else None
        self._memo: dict[str, torch.Tensor] = {}

    def memo(self, key: str, compute: Callable[[], torch.Tensor]) -> torch.Tensor:
        """``compute()``, once per view under ``key`` (critics that share a lookup, e.g. the corridor fields)."""
        if key not in self._memo:
            self._memo[key] = compute()
        return self._memo[key]

    @cached_property
    def robot(self) -> torch.Tensor:
        """``(..., 5)``: x, y, theta, v, omega in W."""
        return self.states[..., ROBOT]

    @cached_property
    def obj(self) -> torch.Tensor:
        """``(..., 6)``: x, y, theta and their velocities in W."""
        return self.states[..., OBJECT]

    @cached_property
    def to_goal(self) -> torch.Tensor:
        """``(..., 2)``: from the object centre to the goal."""
        return self.goal - self.obj[..., 0:2]

    @cached_property
    def angle_to_goal(self) -> torch.Tensor:
        """The direction from the object centre to the goal in W [rad] (C4's and the plate lead's)."""
        return torch.atan2(self.to_goal[..., 1], self.to_goal[..., 0])

    @cached_property
    def distance(self) -> torch.Tensor:
        """The object-goal distance [m]: straight, or for a pose goal along its guide curve
        (:meth:`~mobipush.control.pose_goal.PoseGuide.distance_to_go`)."""
        if self._along is not None:
            return self._along.distance_to_go(self.obj[..., 0:2])
        return torch.linalg.vector_norm(self.to_goal, dim=-1)

    @cached_property
    def previous_distance(self) -> torch.Tensor:
        """The object-goal distance one step earlier [m] (as :attr:`distance`)."""
        if self._along is not None:
            return self._along.distance_to_go(self.states[..., PREVIOUS_XY])
        return torch.linalg.vector_norm(self.goal - self.states[..., PREVIOUS_XY], dim=-1)

    @cached_property
    def object_in_robot(self) -> torch.Tensor:
        """``(..., 2)``: the object centre in R."""
        return point_in_frame(self.obj[..., 0:2], self.robot[..., 0:2], self.robot[..., 2])

    @cached_property
    def heading(self) -> torch.Tensor:
        """The object heading of the angle critics (see ``heading``) [rad]."""
        if self.heading_mode == "face":
            return self.obj[..., 2]
        line = self.obj[..., 0:2] - self.robot[..., 0:2]
        return torch.atan2(line[..., 1], line[..., 0])

    @cached_property
    def zero(self) -> torch.Tensor:
        return torch.zeros_like(self.distance)

    def penalty(self, where: torch.Tensor, weight: float) -> torch.Tensor:
        """``weight`` where ``where`` holds, else 0 (the step penalties C5-C7)."""
        return torch.where(where, self.zero + weight, self.zero)


def angle_fade(distance: torch.Tensor, radius: float) -> torch.Tensor | float:
    """Weight of an angle critic: 1 far from the goal, falling linearly to 0 at it inside ``radius`` [m] (0: never;
    the direction to a goal the object is on is meaningless)."""
    return (distance / radius).clamp(max=1.0) if radius > 0 else 1.0


@dataclass(frozen=True)
class Critic:
    """One named term of the cost: its weight, whether it is on, and its weighted cost of a :class:`RolloutView`.

    Attributes:
        name: how configs, ablations, records and diagnostics call it.
        weight: its weight (its C of eq 4.9-4.18).
        enabled: off, it is left out of the sum.
    """

    name: ClassVar[str]
    weight: float
    enabled: bool = True

    @property
    def active(self) -> bool:
        """Whether the term counts: on and weighted."""
        return self.enabled and self.weight > 0

    def __call__(self, view: RolloutView) -> torch.Tensor:
        """The weighted cost, shaped like ``view.states[..., 0]``."""
        raise NotImplementedError


@dataclass(frozen=True)
class GoalDistance(Critic):
    """Per step, on the straight object-goal distance (not in the thesis: progress early in the horizon counts)."""

    name: ClassVar[str] = "distance"

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * view.distance


@dataclass(frozen=True)
class Speed(Critic):
    """C1 v^2 of eq 4.9."""

    name: ClassVar[str] = "speed"

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * view.actions[..., 0] ** 2


@dataclass(frozen=True)
class TurnRate(Critic):
    """C2 omega^2 of eq 4.9."""

    name: ClassVar[str] = "turn_rate"

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * view.actions[..., 1] ** 2


@dataclass(frozen=True)
class PredictedVariance(Critic):
    """C3 on the model's predicted position variance [1/m^2] (eq 4.10)."""

    name: ClassVar[str] = "variance"

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * view.states[..., VARIANCE]


@dataclass(frozen=True)
class GoalAngle(Critic):
    """C4 |theta_o - angle to goal| (eq 4.11), faded out inside ``fade_radius`` [m] of the goal (ours).

    For a pose goal the angle is the guide's field ``psi_ref`` (:mod:`mobipush.control.pose_goal`) in place of the
    angle to the goal, and it does not fade: at the goal it is the goal's heading."""

    name: ClassVar[str] = "angle"
    fade_radius: float = 1.0

    def __call__(self, view: RolloutView) -> torch.Tensor:
        if view.guide is not None:
            return self.weight * wrap_angle(view.heading - view.guide.heading(view.obj[..., 0:2])).abs()
        return (self.weight * wrap_angle(view.heading - view.angle_to_goal).abs()
                * angle_fade(view.distance, self.fade_radius))


@dataclass(frozen=True)
class GoalHeading(Critic):
    """A pose goal's final heading (ours; terminal): ``C_h |wrap(theta_o - psi)| (1 - d / radius)`` within ``radius``
    [m] of the goal, 0 beyond it and for a point goal (which asks for no heading)."""

    name: ClassVar[str] = "heading"
    radius: float = 1.0

    def __call__(self, view: RolloutView) -> torch.Tensor:
        if view.guide is None:
            return view.zero
        closeness = (1.0 - view.distance / self.radius).clamp(min=0.0)
        return self.weight * view.guide.yaw_error(view.heading) * closeness


@dataclass(frozen=True)
class Overshoot(Critic):
    """C5 when the object moves away from the goal within ``radius`` [m] of it (eq 4.12)."""

    name: ClassVar[str] = "overshoot"
    radius: float = 1.0

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return view.penalty((view.distance > view.previous_distance) & (view.distance < self.radius), self.weight)


@dataclass(frozen=True)
class OffBumper(Critic):
    """C6 when the object centre is beyond ``half_width`` [m] to the side in R (eq 4.13)."""

    name: ClassVar[str] = "off_bumper"
    half_width: float = 0.335

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return view.penalty(view.object_in_robot[..., 1].abs() > self.half_width, self.weight)


@dataclass(frozen=True)
class RelativeAngle(Critic):
    """C7 when |theta_r - theta_o| exceeds ``max_angle`` [rad] (eq 4.14)."""

    name: ClassVar[str] = "relative_angle"
    max_angle: float = 0.6108652381980153

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return view.penalty(wrap_angle(view.robot[..., 2] - view.heading).abs() > self.max_angle, self.weight)


@dataclass(frozen=True)
class Centring(Critic):
    """Per step, on ``(y / half_width)^2``, the object centre's lateral offset in R (ours, for flat bumpers: a
    plate turns a box only while the box sits near its middle)."""

    name: ClassVar[str] = "centre"
    half_width: float = 0.335

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * (view.object_in_robot[..., 1] / max(self.half_width, 1e-6)) ** 2


@dataclass(frozen=True)
class PlateLead(Critic):
    """Per step, on ``((y - y_ref) / half_width)^2``: a flat plate's lead (ours, not in the thesis).

    A plate turns a box by pushing it off its centre of friction: to turn the box right, the plate must reach
    past the box's centre on the box's left, so the box has to sit on the plate's right half (and on its left
    half to turn left). A box at the wrong end cannot be turned that way at all, and getting it to the other end
    takes a turn the other way first, which C4 punishes at once; a horizon of 2-4 s does not see the payoff.
    This term pays it within the step: the box centre's lateral offset ``y`` in R is drawn to

        y_ref = lead * half_width * clamp(e / turn_angle, -1, 1),   e = wrap(angle to goal - heading),

    the turn still needed (C4's angle, the guide's field for a pose goal; faded out near the goal as C4), so a
    box that must turn right is led onto the plate's right half. Round bumpers leave it out (weight 0): their
    arc turns the box from wherever it sits on it.

    Args:
        half_width: [m], half the plate's width.
        lead: the largest reference offset as a fraction of ``half_width``.
        turn_angle: [rad], the turn at which the reference offset is full.
        fade_radius: [m], inside it the turn fades linearly to 0 at the goal, as C4's does within its own radius
            (0: never fade).
    """

    name: ClassVar[str] = "lead"
    half_width: float = 0.165
    lead: float = 0.6
    turn_angle: float = 0.5235987755982988
    fade_radius: float = 1.0

    def __call__(self, view: RolloutView) -> torch.Tensor:
        if view.guide is not None:
            turn = wrap_angle(view.guide.heading(view.obj[..., 0:2]) - view.heading)
        else:
            turn = wrap_angle(view.angle_to_goal - view.heading)
            turn = turn * angle_fade(view.distance, self.fade_radius)
        half = max(self.half_width, 1e-6)
        reference = self.lead * half * (turn / self.turn_angle).clamp(-1.0, 1.0)
        return self.weight * ((view.object_in_robot[..., 1] - reference) / half) ** 2


@dataclass(frozen=True)
class TerminalDistance(Critic):
    """C8 on the object-goal distance at the horizon's end (eq 4.15)."""

    name: ClassVar[str] = "terminal"

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * view.distance


def replaced(critics: tuple[Critic, ...], swaps: tuple[Critic, ...]) -> tuple[Critic, ...]:
    """``critics`` with each of ``swaps`` in the place of the critic of its name, or appended when none has it."""
    by_name = {c.name: c for c in swaps}
    out = tuple(by_name.pop(c.name, c) for c in critics)
    return out + tuple(c for c in swaps if c.name in by_name)


def critic_overrides(critics: dict, between_obstacles: bool = False) -> tuple[dict, dict, tuple[str, ...]]:
    """A table of critics by name, each ``{"weight": W, "enabled": B}`` (either key), as
    ``(PushCostWeights fields, CorridorWeights fields, names switched off)``.

    A weight goes to the field of the critic that runs: between obstacles the corridor's (``distance`` is then
    ``path_distance``, ``terminal`` ``path_terminal``), else free space's. The corridor's ``angle`` (C11) has no
    single weight: set ``c11_path_angle`` and ``c11_open_space`` in the corridor weights.

    Raises:
        InputError: an unknown critic or key, or a weight that is not a number >= 0.
    """
    from mobipush.errors import InputError

    push, corridor, disabled = {}, {}, []
    for name, table in critics.items():
        if name not in CRITIC_NAMES:
            raise InputError(f"critic {name!r} unknown; known: {', '.join(CRITIC_NAMES)}")
        if not isinstance(table, dict) or not set(table) <= {"weight", "enabled"}:
            raise InputError(f"critic {name}: give a table with 'weight' and/or 'enabled', got {table!r}")
        if "enabled" in table:
            if not isinstance(table["enabled"], bool):
                raise InputError(f"critic {name}: enabled={table['enabled']!r} must be true or false")
            if not table["enabled"]:
                disabled.append(name)
        if "weight" in table:
            weight = table["weight"]
            if isinstance(weight, bool) or not isinstance(weight, int | float) or not weight >= 0:
                raise InputError(f"critic {name}: weight={weight!r} must be a number >= 0")
            if between_obstacles and name in CORRIDOR_WEIGHT_FIELDS:
                corridor[CORRIDOR_WEIGHT_FIELDS[name]] = float(weight)
            elif name in WEIGHT_FIELDS and not (between_obstacles and name == "angle"):
                push[WEIGHT_FIELDS[name]] = float(weight)
            else:
                where = "between obstacles" if between_obstacles else "in free space"
                raise InputError(f"critic {name}: no weight to set {where}")
    return push, corridor, tuple(disabled)
