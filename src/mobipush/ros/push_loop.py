"""A controller on a robot: the watchdog and the episode protocol around any registered controller.

The push controller node is this class between two topics. It acts on every new state (the estimator
publishes them at 10 Hz), and a faster :meth:`PushControlLoop.watchdog` check sends zero as soon as the
state is older than ``stale_timeout`` (0.25 s, design.md section 7), or was NaN, missing or flagged stale,
and once the episode protocol has ended the push (reached, settled, contact lost, timeout). It never
raises on a bad state: a command is always finite, inside the limits, or zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from mobipush.core.episode import (
    FAILED_STOP,
    EpisodeProtocol,
    StopRule,
    check_heading_support,
    checked_goal,
    yaw_error,
)
from mobipush.core.protocols import Controller, PlansAhead
from mobipush.core.state import CONTROL_PERIOD, PushState
from mobipush.errors import InputError

ZERO = np.zeros(2)


class CollisionFlagger(Protocol):
    """Sets a state's collision flags from its poses (:class:`~mobipush.planning.collisions.PoseCollisions`)."""

    def flag(self, state: PushState) -> PushState: ...


@dataclass
class LoopOutput:
    """What one call decided.

    Attributes:
        command: ``(2,)`` ``[v, omega]`` to publish, or None (nothing to publish now).
        status: ``waiting`` (no goal or no state yet), ``running``, ``stopped`` (watchdog) or ``finished``.
        reason: why it stopped or finished (a stop reason of the protocol, or the watchdog's).
        info: the controller's diagnostics numbers (costs, timings) when it acted.
    """

    command: np.ndarray | None
    status: str
    reason: str | None = None
    info: dict = field(default_factory=dict)


def plan_costs(controller) -> dict:
    """The last plan's costs of a planning controller (``best_cost``, ``mean_cost``, ``effective_samples``, and
    ``cost.NAME`` for each cost term of the chosen plan: :meth:`~mobipush.core.protocols.PlansAhead.plan_summary`),
    else {}."""
    return controller.plan_summary() if isinstance(controller, PlansAhead) else {}


class PushControlLoop:
    """Runs ``controller`` towards a goal on the states it is given, behind a watchdog.

    Args:
        controller: any :class:`~mobipush.core.Controller`.
        limits: the :class:`~mobipush.spec.robot.LimitProfile` every command is clipped to.
        protocol: the episode protocol; its stop rule ends the push (the robot then gets zero).
        stale_timeout: a state older than this gets zero [s].
        seed: the controller is reset with it at every new goal (reproducible episodes).
        collisions: flags a state's collisions from its poses (a scene's
            :class:`~mobipush.planning.collisions.PoseCollisions`), so the protocol's collision stop works on a lab's
            estimated states, which carry no contact sensing; None: the states' own flags only.
    """

    def __init__(self, controller: Controller, limits, protocol: EpisodeProtocol | None = None,
                 stale_timeout: float = 0.25, seed: int = 0, collisions: CollisionFlagger | None = None):
        if not (math.isfinite(stale_timeout) and stale_timeout > 0):
            raise InputError(f"stale_timeout={stale_timeout} must be positive")
        self.controller, self.limits = controller, limits
        self.protocol = protocol or EpisodeProtocol()
        self.stale_timeout, self.seed = stale_timeout, seed
        self.collisions = collisions
        self.goal: np.ndarray | None = None
        self.state: PushState | None = None
        self.stale_flag = False
        self.status, self.reason = "waiting", None
        self.warnings: dict[str, int] = {}
        self._rule: StopRule | None = None
        self._start_time: float | None = None
        self._zero_sent_at = -math.inf
        self._last_command = ZERO

    # ------------------------------------------------------------------ inputs
    def set_goal(self, goal) -> None:
        """A new goal starts a new episode (the same goal again changes nothing): ``(x, y)``, or a pose goal
        ``(x, y, yaw [rad])`` for a controller that takes headings (InputError for one that does not)."""
        goal = checked_goal(goal, heading=True)
        check_heading_support(self.controller, goal)
        if self.goal is not None and goal.shape == self.goal.shape and np.allclose(goal, self.goal):
            return
        self.goal = goal
        self.controller.reset(self.seed)
        self._rule = StopRule(self.protocol, goal, CONTROL_PERIOD)
        self._start_time = None
        self.status, self.reason = "waiting", None

    def on_state(self, state: PushState, now: float, stale: bool = False) -> LoopOutput:
        """A new state arrived at time ``now``: the command for it (zero when the watchdog or protocol says so)."""
        self.state, self.stale_flag = state, stale
        blocked = self._blocked(now)
        if blocked is not None:
            return blocked
        assert self._rule is not None and self.goal is not None
        if self.collisions is not None:
            state = self.collisions.flag(state)
        if self._start_time is None:
            self._start_time = state.time
            self._rule.start(state)
            self.status = "running"
        else:
            reason = self._rule.update(state)
            if reason is None and state.time - self._start_time >= self.protocol.timeout - 1e-9:
                reason = "timeout"
            if reason is not None:
                return self._finish(reason)
        seen = replace(state, age=max(0.0, round(now - state.time, 6)))  # how old its poses are when acted on
        try:
            command = np.asarray(self.controller.act(seen, self.goal), dtype=float)
        except Exception as err:  # a controller bug must not leave the robot driving
            return self._stop(f"controller error: {type(err).__name__}: {err}")
        if command.shape != (2,) or not np.all(np.isfinite(command)):
            return self._stop("controller returned a non-finite command")
        diagnostics = self.controller.diagnostics
        if diagnostics.warning:
            self._warn(diagnostics.warning)
        failed = diagnostics.failed
        if failed:
            self._warn(failed)
            return self._finish(FAILED_STOP)
        if self.protocol.stop_when_done and diagnostics.done:
            return self._finish("done")
        self.status, self.reason = "running", None
        self._last_command = self.limits.clip_command(command)
        return LoopOutput(self._last_command, "running", info={**(diagnostics.info or {}), **plan_costs(self.controller)})

    def watchdog(self, now: float) -> LoopOutput:
        """The check between states (run it at 50 Hz or more): zero at once when the state went stale, repeated
        every control period while it stays so; otherwise nothing to publish."""
        blocked = self._blocked(now, repeat_only=True)
        return blocked if blocked is not None else LoopOutput(None, self.status, self.reason)

    # ------------------------------------------------------------------ internals
    def _blocked(self, now: float, repeat_only: bool = False) -> LoopOutput | None:
        if self.status == "finished":
            return self._zero(now, "finished", self.reason, repeat_only)
        reason = None
        if self.goal is None:
            reason = "no goal"
        elif self.state is None:
            reason = "no state"
        elif not (np.all(np.isfinite(self.state.robot)) and np.all(np.isfinite(self.state.object))
                  and math.isfinite(self.state.time)):
            reason = "non-finite state"
        elif self.stale_flag:
            reason = "estimator reports a stale state"
        elif now - self.state.time > self.stale_timeout:
            reason = f"state older than {self.stale_timeout:g} s"
        if reason is None:
            return None
        if reason not in ("no goal", "no state"):
            self._warn(reason)
        status = "waiting" if reason in ("no goal", "no state") else "stopped"
        if self.status == "running" or status == "stopped":
            self.status, self.reason = status, reason
        return self._zero(now, status, reason, repeat_only)

    def _zero(self, now: float, status: str, reason: str | None, repeat_only: bool) -> LoopOutput:
        fresh = np.any(self._last_command != 0)
        if repeat_only and not fresh and now - self._zero_sent_at < CONTROL_PERIOD - 1e-9:
            return LoopOutput(None, status, reason)
        self._zero_sent_at, self._last_command = now, ZERO
        return LoopOutput(ZERO.copy(), status, reason)

    def _finish(self, reason: str) -> LoopOutput:
        self.status, self.reason = "finished", reason
        self._last_command = ZERO
        return LoopOutput(ZERO.copy(), "finished", reason)

    def _stop(self, reason: str) -> LoopOutput:
        self._warn(reason)
        self.status, self.reason = "stopped", reason
        self._last_command = ZERO
        return LoopOutput(ZERO.copy(), "stopped", reason)

    def _warn(self, kind: str) -> None:
        self.warnings[kind] = self.warnings.get(kind, 0) + 1


STATUS_STATES = ("idle", "pushing", "arrived", "stalled", "failed", "stale")
"""``push_status`` ``state`` values (design.md section 7)."""

_ARRIVING_STOPS = ("reached", "arrived", "settled", "done")


def push_status(loop: PushControlLoop, controller: str) -> dict:
    """The ``push_status`` JSON object of ``loop`` now: ``state`` (:data:`STATUS_STATES`), ``goal`` ([x, y] or
    None), ``distance`` (object to goal [m], None before a state), ``stop_reason`` and ``controller``.

    ``arrived``: the protocol ended the push cleanly within its success radius (and, for a pose goal ``[x, y, yaw
    (rad)]``, with the heading within its ``yaw_tolerance``; ``yaw_error`` [deg] is then given too); ``stalled``: it
    ended cleanly farther away or turned otherwise, or stopped making progress; ``failed``: timeout, contact lost,
    collision or a controller error; ``stale``: a goal but no usable state (old, NaN, missing or flagged stale);
    ``idle``: no goal.
    """
    distance = heading_error = None
    pose = loop.goal is not None and len(loop.goal) == 3
    if loop.goal is not None and loop.state is not None and np.all(np.isfinite(loop.state.object[0:3])):
        distance = round(float(np.hypot(*(loop.state.object[0:2] - loop.goal[0:2]))), 4)
        if pose:
            heading_error = round(yaw_error(loop.state.object[None, :], loop.goal), 2)
    if loop.goal is None:
        state = "idle"
    elif loop.status == "running":
        state = "pushing"
    elif loop.status == "finished":
        near = distance is not None and distance < loop.protocol.success_radius and (
            not pose or (heading_error is not None and heading_error <= loop.protocol.yaw_tolerance))
        state = ("arrived" if near else "stalled") if loop.reason in _ARRIVING_STOPS else (
            "stalled" if loop.reason == "stalled" else "failed")
    elif loop.status == "stopped" and loop.reason is not None and loop.reason.startswith("controller"):
        state = "failed"
    else:
        state = "stale"
    status = {"state": state, "goal": None if loop.goal is None else [float(v) for v in loop.goal],
              "distance": distance, "stop_reason": loop.reason, "controller": controller}
    if pose:
        status["yaw_error"] = heading_error
    return status
