"""The two contracts everything else is written against: a :class:`Controller` and a :class:`Plant`.

A controller turns a :class:`~mobipush.core.state.PushState` and a goal into a velocity command; a plant
takes that command for one control period and reports the next state. :class:`mobipush.world.World` is a
plant, and so is the ROS bridge to a real robot; the episode loop (:mod:`mobipush.core.episode`) runs any
controller on any plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from mobipush.core.state import PushState


@dataclass
class Diagnostics:
    """What a controller reports about its last :meth:`Controller.act` call.

    Attributes:
        warning: why the last command was a safety stop (NaN or stale state), else None.
        done: the controller considers its task finished (it arrived, or stopped gaining); it keeps
            commanding zero until :meth:`Controller.reset` or a new goal.
        info: free-form numbers for logs and plots (costs, timings).
        failed: why the controller cannot go on (it keeps commanding zero); the episode stops with the stop
            reason ``controller_failed``. None while it can.
    """

    warning: str | None = None
    done: bool = False
    info: dict | None = None
    failed: str | None = None

    def clear(self) -> None:
        self.warning, self.done, self.info, self.failed = None, False, None, None


@runtime_checkable
class Controller(Protocol):
    """Anything that pushes: the MPPI, the baselines, a collection policy, a third-party controller.

    ``act`` must return a command ``[v, omega]`` inside the controller's limits for every input: a NaN or
    stale state gives zero and sets ``diagnostics.warning`` rather than raising.
    """

    diagnostics: Diagnostics

    def reset(self, seed: int | None = None) -> None:
        """Start an episode. With ``seed``, the controller restarts as if freshly built with that seed (the
        episode then depends on the seed alone); without, it keeps what it has learnt so far."""
        ...

    def act(self, state: PushState, goal) -> np.ndarray:
        """The command ``(2,)`` for ``state`` and the object goal ``(x, y)`` in W."""
        ...


@runtime_checkable
class Plant(Protocol):
    """Something that takes velocity commands: the simulated world, or the robot behind ROS.

    Attributes:
        control_dt: the period one :meth:`step` covers [s].
        limits: the :class:`~mobipush.robot.LimitProfile` commands are clipped to.
    """

    control_dt: float

    @property
    def limits(self): ...

    @property
    def state(self) -> PushState:
        """The latest state (its ``time`` is the plant's clock)."""
        ...

    def reset(self, goal, **placement) -> PushState:
        """Start an episode towards ``goal``. A simulator also places robot and object (keyword arguments);
        a real robot waits for a fresh state."""
        ...

    def step(self, command) -> PushState:
        """Apply ``(v, omega)`` for one control period and return the new state."""
        ...
