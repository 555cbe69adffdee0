"""``AdaptivePushing``: the adaptive pushing controller of Krivic et al. (thesis section 4.2.1, eq 4.19-4.29).

The controller pushes the object along a push direction at a speed set by how well that direction points
at the goal, and steers with the error of the object's movement direction. Per control step:

1. eq 4.19: the movement-direction error ``gamma`` between the object-goal direction and the object's
   last displacement;
2. eq 4.20-4.26: the feedforward velocity ``v_ref = psi_push(alpha) d_push + psi_relocate(alpha) d_relocate``,
   where ``alpha`` is the angle between the push direction and the object-goal direction, and ``psi_push``
   comes from a von Mises model of the ``alpha`` of successful pushes. The model's ``(mu, kappa)`` is the
   MAP estimate under a conjugate prior, updated online from the pushes that moved the object at the goal;
3. eq 4.27: the feedback ``- (K_mu mu_gamma + K_gamma gamma) n`` across the push direction, where
   ``mu_gamma`` is the running mean of ``gamma`` and ``n`` the push direction turned by +90 deg;
4. eq 4.28-4.29: conversion of the planar velocity ``v_u`` to ``(v, omega)`` for the non-holonomic base.

Choices of ours, where the thesis leaves things open (README, "The baselines"):

- The push direction. Krivic et al. model the object as a disc, pushed along the line from the robot to its
  centre (``push_direction="line"``). Our bumper carries a box on its flat face, so for boxes the default is
  the normal of the pushed face (``"face"``): the line to the centre of a box pushed off-centre points up to
  20 deg away from where the box goes.
- ``psi_push`` is the von Mises density scaled to a peak of 1, ``exp(kappa (cos(alpha - mu) - 1))``; the raw
  density of eq 4.25 can exceed 1, which eq 4.26's square root does not allow.
- The feedback of eq 4.27 is scaled by the feedforward speed (the gains set a direction change, not a
  velocity), bounded by ``max_feedback``, and damped by the object's yaw rate (``k_spin``): a box keeps
  turning after its direction error has closed, which a disc model cannot know.
- eq 4.29 is read in the robot frame: ``omega = K_omega * atan2`` of ``v_u`` expressed in R, i.e. the heading
  error (with ``K_omega = 1`` 1/s, as printed).
- The speed ramps down inside ``slow_radius`` of the goal, so the object stops near it instead of being run
  through it.
- ``k_contact`` (off by default, so the controller is Krivic et al.'s): a feedback term on where the bumper
  touches the pushed face, steering the contact back to the face's centre. A box pushed off-centre turns and
  slides sideways; the direction feedback corrects only after the box has gone astray.
- Relocation (``psi_relocate``) is off, as in the thesis; ``relocate=True`` turns it on, with ``d_relocate``
  across the push direction, to the side that turns it towards ``mu`` (for a disc: the robot moves right to
  turn the push line left).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.optimize import brentq
from scipy.special import i0e, i1e

from mobipush.control.shell import ControllerShell
from mobipush.errors import InputError
from mobipush.geometry import wrap_angle
from mobipush.spec.robot import LimitProfile, limit_profile

MAX_KAPPA = 500.0
"""Upper bound of the concentration estimate (a near-degenerate sample would otherwise give infinity)."""


def bessel_ratio(kappa: float) -> float:
    """``A(kappa) = I1(kappa) / I0(kappa)``: the mean resultant length of a von Mises(kappa)."""
    return float(i1e(kappa) / i0e(kappa))


def inverse_bessel_ratio(r: float) -> float:
    """The ``kappa`` with ``A(kappa) = r`` for ``r`` in [0, 1); capped at :data:`MAX_KAPPA`."""
    if not 0.0 <= r < 1.0:
        raise ValueError(f"mean resultant length must be in [0, 1), got {r}")
    if r < 1e-9:
        return 0.0
    if r >= bessel_ratio(MAX_KAPPA):
        return MAX_KAPPA
    return float(brentq(lambda k: bessel_ratio(k) - r, 1e-12, MAX_KAPPA, xtol=1e-10))


def von_mises_density(alpha: float | np.ndarray, mu: float, kappa: float) -> float | np.ndarray:
    """Eq 4.23: ``exp(kappa cos(alpha - mu)) / (2 pi I0(kappa))``."""
    return np.exp(kappa * (np.cos(np.asarray(alpha) - mu) - 1.0)) / (2.0 * math.pi * i0e(kappa))


@dataclass(frozen=True)
class VonMisesPrior:
    """Conjugate prior ``p(mu, kappa) ∝ I0(kappa)^-c0 exp(kappa R0 cos(mu - mu0))`` (Guttorp and Lockhart).

    It is parametrised by the MAP it gives on its own (``mu0``, ``kappa0``) and its weight ``strength`` in
    pseudo-observations; then ``R0 = strength * A(kappa0)``. The default is a disc with uniform friction:
    pushing straight through the centre (``mu0 = 0``) works best, and success falls off symmetrically.
    """

    mu0: float = 0.0
    kappa0: float = 1.0
    strength: float = 20.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mu0) and math.isfinite(self.kappa0) and self.kappa0 >= 0):
            raise InputError(f"von Mises prior needs finite mu0 and kappa0 >= 0, got {self.mu0}, {self.kappa0}")
        if not (math.isfinite(self.strength) and self.strength >= 0):
            raise InputError(f"von Mises prior strength={self.strength} must be >= 0")


def von_mises_map(angles: np.ndarray, prior: VonMisesPrior) -> tuple[float, float]:
    """Eq 4.24: the MAP ``(mu, kappa)`` of a von Mises given successful-push angles ``(n,)`` and a prior.

    The posterior is ``I0(kappa)^-(c0 + n) exp(kappa R_n cos(mu - mu_n))`` with
    ``R_n (cos mu_n, sin mu_n) = R0 (cos mu0, sin mu0) + sum_i (cos a_i, sin a_i)``, so
    ``mu = mu_n`` and ``kappa`` solves ``A(kappa) = R_n / (c0 + n)``. With ``strength = 0`` this is the MLE.
    """
    angles = np.asarray(angles, dtype=float).reshape(-1)
    r0 = prior.strength * bessel_ratio(prior.kappa0)
    c = r0 * math.cos(prior.mu0) + float(np.cos(angles).sum())
    s = r0 * math.sin(prior.mu0) + float(np.sin(angles).sum())
    weight = prior.strength + len(angles)
    if weight <= 0:
        return prior.mu0, prior.kappa0
    resultant = math.hypot(c, s)
    mu = math.atan2(s, c) if resultant > 0 else prior.mu0
    return mu, inverse_bessel_ratio(min(resultant / weight, 1.0 - 1e-12))


def direction_error(goal: np.ndarray, obj_prev: np.ndarray, obj_now: np.ndarray) -> float:
    """Eq 4.19: ``atan2(goal - o_{t-1}) - atan2(o_t - o_{t-1})``, wrapped [rad]."""
    to_goal = goal - obj_prev
    moved = obj_now - obj_prev
    return float(wrap_angle(math.atan2(to_goal[1], to_goal[0]) - math.atan2(moved[1], moved[0])))


def push_direction(robot: np.ndarray, obj: np.ndarray, mode: str) -> float:
    """Direction of the push [rad]: ``"line"``, robot centre to object centre (Krivic et al.'s disc), or
    ``"face"``, the normal of the pushed face, i.e. the object's x axis (the robot starts on its -x side)."""
    if mode == "face":
        return float(obj[2])
    line = obj[0:2] - robot[0:2]
    return math.atan2(line[1], line[0])


def contact_offset(robot: np.ndarray, obj: np.ndarray) -> float:
    """The robot centre's offset along the pushed face [m]: its y in the object frame (positive: left of the
    face's centre, seen from behind the box)."""
    dx, dy = robot[0] - obj[0], robot[1] - obj[1]
    return float(-math.sin(obj[2]) * dx + math.cos(obj[2]) * dy)


def push_angle(direction: float, obj_xy: np.ndarray, goal: np.ndarray) -> float:
    """``alpha``: the object-goal direction relative to the push direction [rad] (0: pushing at the goal)."""
    to_goal = goal - obj_xy
    return float(wrap_angle(math.atan2(to_goal[1], to_goal[0]) - direction))


def activations(alpha: float, mu: float, kappa: float) -> tuple[float, float]:
    """Eq 4.25-4.26 with the density scaled to a peak of 1: ``(psi_push, psi_relocate)``."""
    psi_push = math.exp(kappa * (math.cos(alpha - mu) - 1.0))
    return psi_push, math.sqrt(max(0.0, 1.0 - psi_push**2))


def unicycle_command(v_u: np.ndarray, theta: float, k_omega: float = 1.0) -> tuple[float, float]:
    """Eq 4.28-4.29: a planar velocity ``v_u`` (2,) in W to ``(v, omega)`` for a base heading ``theta``.

    ``v = cos(theta) v_x + sin(theta) v_y`` and ``omega = k_omega * atan2`` of ``v_u`` in the robot frame.
    A zero ``v_u`` gives ``(0, 0)``.
    """
    if not np.any(v_u):
        return 0.0, 0.0
    c, s = math.cos(theta), math.sin(theta)
    v = c * v_u[0] + s * v_u[1]
    heading_error = math.atan2(-s * v_u[0] + c * v_u[1], c * v_u[0] + s * v_u[1])
    return float(v), float(k_omega * heading_error)


@dataclass(frozen=True)
class AdaptiveConfig:
    """Parameters of :class:`AdaptivePushing` (README, "The baselines", says how they were tuned).

    Args:
        push_speed: feedforward speed ``|v_ref|`` at ``psi_push = 1`` [m/s].
        k_gamma: feedback gain on ``gamma``, relative to the feedforward speed [1/rad].
        k_mu: feedback gain on the running mean ``mu_gamma``, relative to the feedforward speed [1/rad].
        k_omega: yaw-rate gain of eq 4.29 [1/s].
        gamma_window: steps in the running mean ``mu_gamma``.
        prior: the von Mises prior (a disc with uniform friction).
        min_motion: gamma is taken as 0 while the object moved less than this in one step [m].
        success_tolerance: a step is a successful push when ``|gamma|`` is below this [rad] ...
        min_displacement: ... and the object moved at least this far towards the goal [m].
        memory: at most this many successful-push angles are kept (the oldest are forgotten).
        slow_radius: inside this object-goal distance the speed ramps down linearly [m] ...
        min_speed_fraction: ... to this fraction of ``push_speed`` at the goal.
        push_direction: ``"face"`` (the pushed face's normal; for boxes) or ``"line"`` (robot centre to object
            centre: Krivic et al.'s disc model; for cylinders).
        max_feedback: bound of the feedback term relative to the feedforward speed (about the tangent of the
            largest steering angle it may add), so the bumper keeps the object inside its +-35 deg arc.
        k_spin: damping of the object's yaw rate in the feedback [s/rad]: our addition (Krivic et al.
            ignore angular velocities).
        k_contact: feedback on the robot's offset along the pushed face from its centre [1/m] (``face`` push
            direction only; 0 leaves it out, as Krivic et al. do): our addition, it steers the contact back to
            the middle of the face.
        relocate: use ``psi_relocate`` (off in the thesis, since the base cannot move sideways).
        limits: ``"sim"``, ``"real"`` or a :class:`LimitProfile`.

    The defaults are trial 62 of the joint search in ``benchmarks/search_adaptive.py`` (to three significant
    digits; ``results/adaptive-search/``); :data:`HAND_TUNED` are the settings before it.
    """

    push_speed: float = 0.449
    k_gamma: float = 0.354
    k_mu: float = 0.702
    k_omega: float = 1.73
    gamma_window: int = 5
    prior: VonMisesPrior = field(default_factory=lambda: VonMisesPrior(kappa0=2.12, strength=40.0))
    min_motion: float = 0.002
    success_tolerance: float = math.radians(12.2)
    min_displacement: float = 0.005
    memory: int = 500
    slow_radius: float = 0.751
    min_speed_fraction: float = 0.0991
    relocate: bool = False
    push_direction: str = "face"
    max_feedback: float = 0.508
    k_spin: float = 1.15
    k_contact: float = 2.02
    limits: str | LimitProfile = "sim"

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if name in ("prior", "limits", "relocate", "k_gamma", "k_mu", "push_direction", "k_spin", "k_contact"):
                continue
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"AdaptiveConfig.{name}={value} must be positive")
        for name in ("k_gamma", "k_mu", "k_spin", "k_contact"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"AdaptiveConfig.{name}={getattr(self, name)} must be finite")
        if self.push_direction not in ("face", "line"):
            raise InputError(f"AdaptiveConfig.push_direction={self.push_direction!r} must be 'face' or 'line'")
        if self.min_speed_fraction > 1:
            raise InputError(f"AdaptiveConfig.min_speed_fraction={self.min_speed_fraction} must be <= 1")

    @property
    def limit_profile(self) -> LimitProfile:
        return limit_profile(self.limits)


HAND_TUNED: dict = {  # AdaptiveConfig before the joint search (its trial 0): Krivic et al. without the contact term
    "push_speed": 0.5, "k_gamma": 0.6, "k_mu": 0.2, "k_omega": 1.0, "gamma_window": 10, "slow_radius": 0.5,
    "min_speed_fraction": 0.15, "max_feedback": 0.4, "k_spin": 2.0, "k_contact": 0.0,
    "success_tolerance": math.radians(10.0), "prior": VonMisesPrior(kappa0=1.0, strength=20.0),
}


class AdaptivePushing(ControllerShell):
    """The adaptive pushing controller (``reset()``, ``act(state, goal)``), learning ``(mu, kappa)`` online.

    The learnt model persists across :meth:`reset` (Krivic et al. adapt over many pushes); ``reset(seed)``
    and :meth:`forget` go back to the prior, so an episode run after ``reset(seed)`` depends on nothing else.
    """

    def __init__(self, config: AdaptiveConfig | None = None):
        self.config = config or AdaptiveConfig()
        super().__init__(self.config.limits)
        self._angles: deque[float] = deque(maxlen=self.config.memory)
        self.mu, self.kappa = von_mises_map(np.zeros(0), self.config.prior)
        self.reset()

    def settings(self) -> dict:
        return {"adaptive": asdict(self.config)}

    def restart(self, seed: int | None = None) -> None:
        """Start a new push: forget the previous object position and the direction errors. With ``seed``
        (the controller has no randomness of its own) also forget the learnt angles, as a fresh controller."""
        self._previous: tuple[np.ndarray, float] | None = None  # object xy, alpha at that time
        self._gammas: deque[float] = deque(maxlen=self.config.gamma_window)
        if seed is not None:
            self.forget()

    def forget(self) -> None:
        """Drop the learnt successful-push angles and go back to the prior."""
        self._angles.clear()
        self.mu, self.kappa = von_mises_map(np.zeros(0), self.config.prior)

    @property
    def successful_angles(self) -> np.ndarray:
        """The ``alpha`` of the remembered successful pushes, ``(n,)``."""
        return np.array(self._angles)

    def _learn(self, goal: np.ndarray, obj_xy: np.ndarray) -> float:
        """Eq 4.19 for the last step; record its alpha when it was a successful push. Returns gamma."""
        if self._previous is None:
            return 0.0
        prev_xy, prev_alpha = self._previous
        advanced = np.linalg.norm(goal - prev_xy) - np.linalg.norm(goal - obj_xy)
        if np.linalg.norm(obj_xy - prev_xy) < self.config.min_motion:
            return 0.0  # (almost) no movement: the direction error is undefined
        gamma = direction_error(goal, prev_xy, obj_xy)
        if abs(gamma) < self.config.success_tolerance and advanced > self.config.min_displacement:
            self._angles.append(prev_alpha)
            self.mu, self.kappa = von_mises_map(self.successful_angles, self.config.prior)
        return gamma

    def planar_velocity(self, robot: np.ndarray, obj: np.ndarray, goal: np.ndarray, gamma: float) -> np.ndarray:
        """Eq 4.20-4.27: the planar velocity ``v_u`` (2,) in W for the current alpha and gamma."""
        cfg = self.config
        direction = push_direction(robot, obj, cfg.push_direction)
        d_push = np.array([math.cos(direction), math.sin(direction)])
        left = np.array([-d_push[1], d_push[0]])  # d_push turned by +90 deg
        alpha = push_angle(direction, obj[0:2], goal)
        psi_push, psi_relocate = activations(alpha, self.mu, self.kappa)
        distance = float(np.linalg.norm(goal - obj[0:2]))
        speed = cfg.push_speed * min(1.0, max(cfg.min_speed_fraction, distance / cfg.slow_radius))
        v_ref = psi_push * speed * math.copysign(1.0, math.cos(alpha)) * d_push  # eq 4.20-4.21
        if cfg.relocate:  # eq 4.22: move across the push line so that alpha approaches mu
            v_ref = v_ref - psi_relocate * speed * math.copysign(1.0, math.sin(alpha - self.mu)) * left
        mu_gamma = float(np.mean(self._gammas)) if self._gammas else 0.0
        feedback = cfg.k_mu * mu_gamma + cfg.k_gamma * gamma - cfg.k_spin * float(obj[5])
        if cfg.k_contact and cfg.push_direction == "face":  # robot left of the face's centre: steer right
            feedback += cfg.k_contact * contact_offset(robot, obj)
        feedback = float(np.clip(feedback, -cfg.max_feedback, cfg.max_feedback))
        return v_ref - feedback * psi_push * speed * left  # eq 4.27

    def unusable_state(self) -> None:
        self._previous = None  # the next usable state starts the direction errors afresh

    def decide(self, state, robot: np.ndarray, obj: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Eq 4.19-4.29 for a usable state: learn from the last step, then the planar velocity as a command."""
        gamma = self._learn(goal, obj[0:2])
        self._gammas.append(gamma)
        v_u = self.planar_velocity(robot, obj, goal, gamma)
        v, omega = unicycle_command(v_u, float(robot[2]), self.config.k_omega)  # eq 4.28-4.29
        alpha = push_angle(push_direction(robot, obj, self.config.push_direction), obj[0:2], goal)
        self._previous = (obj[0:2].copy(), alpha)
        return np.array([v, omega])
