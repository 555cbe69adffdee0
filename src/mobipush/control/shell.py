"""``ControllerShell``: what every controller's ``act`` does around its own decision, written once.

In the style of Stable-Baselines3's ``predict`` around ``_predict``: :meth:`ControllerShell.act` checks the goal,
runs the safety gate (a NaN, inf, malformed or stale state gives zero and a warning), clears the last warning,
asks the controller's :meth:`~ControllerShell.decide` for a command and clips it to the limits;
:meth:`~ControllerShell.reset` clears the diagnostics and the gate and calls :meth:`~ControllerShell.restart`. A
controller implements its decision and what it does on a new episode, nothing else; it reports its settings
for the records with :meth:`~ControllerShell.settings`.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import ClassVar

import numpy as np

from mobipush.control.inputs import STALE_AGE, SafetyGate
from mobipush.core.episode import checked_goal
from mobipush.core.protocols import Diagnostics
from mobipush.core.state import PushState
from mobipush.spec.robot import LimitProfile, limit_profile


def limits_record(limits: str | LimitProfile) -> str | dict:
    """How a record names a controller's limits: a shipped profile's name, else the profile's fields."""
    return limits if isinstance(limits, str) else asdict(limits)


class ControllerShell:
    """Base of the built-in controllers (a :class:`~mobipush.core.Controller`).

    Args:
        limits: the command bounds (a profile or a shipped profile's name); ``self.limits`` is the profile.
        stale_timeout: a state older than this (its ``age``) is stale [s].
        needs_goal: ``act`` checks the goal (False for a controller that ignores it: random collection commands).
    """

    takes_heading: ClassVar[bool] = False
    """Whether :meth:`decide` plans for a pose goal's heading (``(x, y, yaw)``); one that does not is refused pose
    goals (:func:`mobipush.core.episode.check_heading_support`), never scored on the position alone."""

    def __init__(self, limits: str | LimitProfile = "sim", stale_timeout: float = STALE_AGE, needs_goal: bool = True):
        self.limits_spec = limits
        self.limits = limit_profile(limits)
        self.diagnostics = Diagnostics()
        self.needs_goal = needs_goal
        self._gate = SafetyGate(type(self).__name__, stale_timeout)

    @property
    def last_warning(self) -> str | None:
        """Why the last command was a safety stop, or None (``diagnostics.warning``)."""
        return self.diagnostics.warning

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: clear the diagnostics and the gate's warnings, then :meth:`restart` (``seed``: as if
        freshly built with it)."""
        self.diagnostics.clear()
        self._gate.reset()
        self.restart(seed)

    def act(self, state: PushState, goal) -> np.ndarray:
        """The command ``[v, omega]`` for ``state`` and the object goal ``(x, y)``, inside the limits: zero and a
        warning for an unusable state (:meth:`unusable_state` says what the controller forgets then)."""
        admitted = self.admit(state, goal)
        if admitted is None:
            return np.zeros(2)
        return self.limits.clip_command(self.decide(state, *admitted))

    def admit(self, state: PushState, goal) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
        """The checks before a decision: ``(robot (5,), object (6,), goal (2,) or (3,))`` of a usable state (the
        last warning cleared), or None after the safety gate recorded why it is not (and :meth:`unusable_state`).

        Raises:
            InputError: the goal is not two finite numbers, or three for a controller that takes headings (a
                caller's bug, not a sensor glitch).
        """
        goal = checked_goal(goal, heading=self.takes_heading) if self.needs_goal else goal
        arrays = self._gate.check(state, self.diagnostics)
        if arrays is None:
            self.unusable_state()
            return None
        self.diagnostics.warning = None
        return arrays[0], arrays[1], goal

    def safety_stop(self, kind: str, reason: str) -> np.ndarray:
        """Record a safety stop of ``kind`` (``stale``, ``no_plan``, ...) for ``reason``, warning once per kind and
        episode, and return the zero command."""
        return self._gate.stop(kind, reason, self.diagnostics)

    # ------------------------------------------------------------------ what a controller implements
    def decide(self, state: PushState, robot: np.ndarray, obj: np.ndarray, goal) -> np.ndarray:
        """The command ``(2,)`` for a usable state: ``robot (5,)`` and ``obj (6,)`` are its checked arrays (clipped
        to the limits afterwards)."""
        raise NotImplementedError

    def restart(self, seed: int | None) -> None:
        """What a new episode resets beyond the diagnostics (``seed``: reseed the controller's randomness)."""

    def unusable_state(self) -> None:
        """What the controller forgets when a state is unusable (nothing by default)."""

    def settings(self) -> dict:
        """The JSON-able settings that decide how the controller behaves, for the records (no seed, no device)."""
        return {}
