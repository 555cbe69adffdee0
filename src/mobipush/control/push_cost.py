"""The pushing cost of thesis eq 4.8-4.15, over whole batches of rollouts.

Works on any leading dimensions of the rollout state of :mod:`mobipush.control.push_dynamics`
(``(K, T, 14)`` inside the engine, ``(K, 14)`` per step), so one implementation serves our engine and
step-wise MPPI libraries alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import torch

from mobipush.control.critics import (
    CRITIC_NAMES,
    HEADINGS,
    Centring,
    Critic,
    GoalAngle,
    GoalDistance,
    GoalHeading,
    OffBumper,
    Overshoot,
    PlateLead,
    PredictedVariance,
    RelativeAngle,
    RolloutView,
    Speed,
    TerminalDistance,
    TurnRate,
)
from mobipush.control.pose_goal import GUIDE_CURVES, PoseGuide
from mobipush.control.release import ReleaseStop
from mobipush.errors import InputError

_NOT_WEIGHTS = ("disabled", "guide_curve", "distance_along_guide")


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
        c_lead: per step, a flat plate's lead (:class:`~mobipush.control.critics.PlateLead`): the box drawn to the
            plate's half on the side it must turn to (not in the thesis; 0, the round bumper's, leaves it out; the
            registry sets it for flat-bumpered robots in free space: :data:`mobipush.registry.FLAT_PLATE_WEIGHTS`).
            ``lead`` (the largest reference offset in half widths) and ``lead_turn_angle`` [rad] shape its reference,
            which fades linearly to 0 at the goal inside ``lead_fade_radius`` [m] (0: never).
        disabled: names of critics switched off (:data:`~mobipush.control.critics.CRITIC_NAMES`; e.g.
            ``("variance",)``: C3 off), here and between obstacles.
        c_heading: a pose goal's final-heading weight C_h [1/rad] (terminal, within ``heading_radius`` of the goal;
            :class:`~mobipush.control.critics.GoalHeading`). Point goals leave it out.
        heading_radius: [m], where C_h starts to count, growing linearly to its full weight at the goal.
        guide_gain: [1/m], how sharply C4's field turns an object off a pose goal's guide curve back to it.
        guide_curve: a pose goal's guide curve (:mod:`mobipush.control.pose_goal`): ``hermite``, a cubic Hermite
            curve between the two poses, or ``dubins``, the shortest path of bounded curvature (worse on tuning seeds:
            docs, "Goals with a heading").
        guide_stretch: the Hermite curve's end tangents as a fraction of the start-goal distance.
        guide_radius: [m], the Dubins path's turning radius.
        distance_along_guide: the distance critics take a pose goal's distance to go along its guide (False: the
            straight distance).
        c_release: [1/m], the release cost of a point goal's push (:class:`~mobipush.control.release.ReleaseStop`:
            a rollout's costs end where the object crosses the arrival radius, and the rest point of the slide after
            it costs ``c_release`` per metre from the goal; not in the thesis). 50, tuned on tuning seeds
            (docs/tutorials/tune-controller.md, "The push's end"); 0 leaves it out, the thesis's cost.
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
    c_lead: float = 0.0
    lead: float = 0.6
    lead_turn_angle: float = math.radians(30.0)
    lead_fade_radius: float = 1.0
    disabled: tuple[str, ...] = ()
    c_heading: float = 20.0
    heading_radius: float = 1.0
    guide_gain: float = 1.0
    guide_curve: str = "hermite"
    guide_stretch: float = 1.4
    guide_radius: float = 1.0
    distance_along_guide: bool = True
    c_release: float = 50.0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if name not in _NOT_WEIGHTS and not (math.isfinite(value) and value >= 0):
                raise InputError(f"push cost weight {name}={value} must be finite and >= 0")
        if self.guide_curve not in GUIDE_CURVES:
            raise InputError(f"push cost guide_curve={self.guide_curve!r}: choose one of {', '.join(GUIDE_CURVES)}")
        for name in ("heading_radius", "guide_gain", "guide_stretch", "guide_radius", "lead_turn_angle"):
            if getattr(self, name) <= 0:
                raise InputError(f"push cost weight {name}={getattr(self, name)} must be positive")
        object.__setattr__(self, "disabled", tuple(self.disabled))
        unknown = sorted(set(self.disabled) - set(CRITIC_NAMES))
        if unknown:
            raise InputError(f"push cost disabled={list(self.disabled)}: no critic named {', '.join(unknown)} "
                             f"(known: {', '.join(CRITIC_NAMES)})")


def free_critics(weights: PushCostWeights) -> tuple[tuple[Critic, ...], tuple[Critic, ...]]:
    """The running and terminal critics of eq 4.8-4.15 with ``weights`` (those named in ``weights.disabled`` off)."""
    w = weights
    running = (
        GoalDistance(w.c_distance), Speed(w.c1_velocity), TurnRate(w.c2_turn_rate), PredictedVariance(w.c3_variance),
        GoalAngle(w.c4_angle, fade_radius=w.angle_fade_radius), Overshoot(w.c5_overshoot, radius=w.overshoot_radius),
        OffBumper(w.c6_off_bumper, half_width=w.bumper_half_width),
        RelativeAngle(w.c7_relative_angle, max_angle=w.max_relative_angle),
        Centring(w.c_centre, half_width=w.bumper_half_width),
        PlateLead(w.c_lead, half_width=w.bumper_half_width, lead=w.lead, turn_angle=w.lead_turn_angle,
                  fade_radius=w.lead_fade_radius),
    )
    terminal = (TerminalDistance(w.c8_terminal), GoalHeading(w.c_heading, radius=w.heading_radius))
    return switched(running, w.disabled), switched(terminal, w.disabled)


def switched(critics: tuple[Critic, ...], disabled: tuple[str, ...]) -> tuple[Critic, ...]:
    """``critics`` with those named in ``disabled`` switched off."""
    return tuple(replace(c, enabled=False) if c.name in disabled else c for c in critics)


class PushCost:
    """Running cost ``q`` (eq 4.8) and terminal cost ``phi`` (eq 4.15) for a goal: the sums of named critics.

    Args:
        goal: ``(x, y)`` of the object goal in W.
        weights: :class:`PushCostWeights`; the critics of eq 4.8-4.15 are built from it (:func:`free_critics`).
        heading: the object heading of the angle critics: ``face``, the object's own angle (a box pushed on
            its face, the thesis's eq 4.11 and 4.14), or ``line``, the direction from the robot to the object
            centre (a cylinder: its own angle is how far it has rolled, which says nothing about where a push
            sends it).
        critics: ``(running, terminal)`` in place of :func:`free_critics`'s (e.g. with the corridor's swapped in).
        fixed_goal: the critics hold fields made for ``goal`` (the corridor's): :meth:`set_goal` refuses another.
        release: the push's end for a point goal (:class:`~mobipush.control.release.ReleaseStop`), or None: every
            step of a rollout counts. Whole rollouts ``(..., T, 14)`` only; :meth:`terminal_cost` then scores the
            batch :meth:`running_cost` scored last (the engine calls them in that order).
    """

    def __init__(self, goal, weights: PushCostWeights | None = None, heading: str = "face",
                 critics: tuple[tuple[Critic, ...], tuple[Critic, ...]] | None = None, fixed_goal: bool = False,
                 release: ReleaseStop | None = None):
        if heading not in HEADINGS:
            raise InputError(f"push cost heading={heading!r}: choose one of {', '.join(HEADINGS)}")
        self.heading = heading
        self.weights = weights or PushCostWeights()
        self.critics, self.terminal_critics = critics if critics is not None else free_critics(self.weights)
        self._running = tuple(c for c in self.critics if c.active)
        self._last_running: dict[str, torch.Tensor] = {}
        self._last_terminal: dict[str, torch.Tensor] = {}
        self.release = release
        self._arrives: torch.Tensor | None = None
        self.goal = np.full(2, np.nan)
        self.guide: PoseGuide | None = None
        self._goal_t: torch.Tensor | None = None
        self._fixed_goal = False
        self.set_goal(goal)
        self._fixed_goal = fixed_goal

    def set_goal(self, goal, start=None) -> None:
        """Change the goal (the controller calls this each step): a point ``(x, y)``, or a pose ``(x, y, yaw
        [rad])``, whose guide curve starts at the object pose ``start (x, y, theta)`` when the goal is new (None:
        a straight approach along the goal's heading)."""
        goal = np.asarray(goal, dtype=float)
        if goal.shape not in ((2,), (3,)) or not np.all(np.isfinite(goal)):
            raise InputError(f"push goal must be two (or three: x, y, yaw) finite numbers, got "
                             f"{np.asarray(goal).tolist()}")
        if goal.shape != self.goal.shape or not np.array_equal(goal, self.goal):
            if self._fixed_goal:
                raise InputError("this cost is made for one goal (a corridor's); plan a new corridor for another")
            self.goal = goal
            self._goal_t = None
            self.guide = None
            if len(goal) == 3:
                w = self.weights
                if start is None:
                    start = (goal[0] - math.cos(goal[2]), goal[1] - math.sin(goal[2]), goal[2])
                self.guide = PoseGuide.between(start, goal, gain=w.guide_gain, curve=w.guide_curve,
                                               stretch=w.guide_stretch, radius=w.guide_radius)
            # the final-heading critic counts for a pose goal only
            self._terminal = tuple(c for c in self.terminal_critics
                                   if c.active and (self.guide is not None or not isinstance(c, GoalHeading)))

    def forget_goal(self) -> None:
        """Forget the goal (a new episode): the next :meth:`set_goal` builds a pose goal's guide afresh, even for the
        same goal. A cost made for one goal keeps it."""
        if not self._fixed_goal:
            self.goal, self.guide, self._goal_t = np.full(2, np.nan), None, None

    def _goal(self, like: torch.Tensor) -> torch.Tensor:
        if self._goal_t is None or self._goal_t.dtype != like.dtype or self._goal_t.device != like.device:
            self._goal_t = torch.as_tensor(self.goal[0:2], dtype=like.dtype, device=like.device)
        return self._goal_t

    def view(self, states: torch.Tensor, actions: torch.Tensor | None = None) -> RolloutView:
        """The :class:`RolloutView` the critics score."""
        return RolloutView(states, actions, self._goal(states), self.heading, self.guide,
                           guide_distance=self.weights.distance_along_guide)

    def object_heading(self, states: torch.Tensor) -> torch.Tensor:
        """The object heading of the angle terms, shaped like ``states[..., 0]`` (see ``heading``)."""
        return self.view(states).heading

    def terms(self, states: torch.Tensor, actions: torch.Tensor) -> dict[str, torch.Tensor]:
        """Each active running critic's weighted cost, by name, shaped like ``states[..., 0]``."""
        view = self.view(states, actions)
        return {critic.name: critic(view) for critic in self._running}

    def terminal_terms(self, final_states: torch.Tensor) -> dict[str, torch.Tensor]:
        """Each active terminal critic's weighted cost, by name, shaped like ``final_states[..., 0]``."""
        view = self.view(final_states)
        return {critic.name: critic(view) for critic in self._terminal}

    def running_cost(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Eq 4.8 per step: ``(..., 14)``, ``(..., 2)`` -> ``(...)``; with a :attr:`release`, whole rollouts'
        costs up to their arrival and the release cost there. The terms are kept for :meth:`sample_breakdown`."""
        self._arrives = None
        releasing = self.release is not None and self.guide is None and states.dim() >= 3
        if not self._running and not releasing:
            return torch.zeros_like(states[..., 0])
        terms = self.terms(states, actions)
        if releasing:
            keep, release, self._arrives = self.release.score(states, self._goal(states))
            terms = {name: cost * keep for name, cost in terms.items()} | {"release": release}
        self._last_running = terms
        return sum(terms.values())

    def terminal_cost(self, final_states: torch.Tensor) -> torch.Tensor:
        """Eq 4.15: ``(..., 14)`` -> ``(...)``; with a :attr:`release`, for the rollouts of the last
        :meth:`running_cost` that never arrive. The terms are kept for :meth:`sample_breakdown`."""
        if not self._terminal:
            return torch.zeros_like(final_states[..., 0])
        terms = self.terminal_terms(final_states)
        arrives = self._arrives
        if arrives is not None and arrives.shape == final_states.shape[:-1]:
            stays = (~arrives).to(final_states.dtype)
            terms = {name: cost * stays for name, cost in terms.items()}
        self._last_terminal = terms
        return sum(terms.values())

    def sample_breakdown(self, index: int | list[int]) -> dict[str, float]:
        """Each active critic's cost of row ``index`` of the last batch :meth:`running_cost` and
        :meth:`terminal_cost` scored (``(K, T)`` rollouts; running critics summed over the horizon), or the mean
        over a list of rows (a sample's scenarios), read from the terms that scoring computed: a few operations,
        not the critics again."""
        running, terminal = self._last_running, self._last_terminal
        if not isinstance(index, int) and len(index) == 1:
            index = int(index[0])
        with torch.inference_mode():
            parts = []
            if running:
                summed = torch.stack(list(running.values()))[:, index].sum(dim=-1)
                parts.append(summed if isinstance(index, int) else summed.mean(dim=-1))
            if terminal:
                final = torch.stack(list(terminal.values()))[:, index]
                parts.append(final if isinstance(index, int) else final.mean(dim=-1))
            values = torch.cat(parts).tolist() if parts else []
        return _by_name(list(running), list(terminal), values)

    def breakdown(self, states: torch.Tensor, actions: torch.Tensor) -> dict[str, float]:
        """Each active critic's cost of one plan ``states (T, 14)``, ``actions (T, 2)``: running critics summed over
        the horizon, terminal critics at its end (a name in both adds up)."""
        with torch.inference_mode():
            running, terminal = self.terms(states, actions), self.terminal_terms(states[-1])
            sums = [cost.sum() for cost in running.values()] + [cost.reshape(()) for cost in terminal.values()]
            values = torch.stack(sums).tolist() if sums else []  # one copy off the device for all terms
        return _by_name(list(running), list(terminal), values)


def _by_name(running: list[str], terminal: list[str], values: list[float]) -> dict[str, float]:
    """``values`` (the running critics', then the terminal critics') by critic name; a name in both adds up."""
    out = dict(zip(running, values[:len(running)], strict=True))
    for name, value in zip(terminal, values[len(running):], strict=True):
        out[name] = out.get(name, 0.0) + value
    return out
