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
        cost_terms: a planning controller's chosen plan: each named cost term's part of its cost (its critics,
            e.g. ``distance``, ``variance``; they sum to the plan's total, so each over the sum is the term's
            share); None when it did not plan.
    """

    warning: str | None = None
    done: bool = False
    info: dict | None = None
    failed: str | None = None
    cost_terms: dict[str, float] | None = None

    def clear(self) -> None:
        self.warning, self.done, self.info, self.failed, self.cost_terms = None, False, None, None, None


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
        limits: the :class:`~mobipush.spec.robot.LimitProfile` commands are clipped to.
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


# ----------------------------------------------------------------------------- capabilities
# What some controllers can do beyond Controller. Harnesses, the ROS nodes and the experiments ask with isinstance
# (``isinstance(controller, PlansAhead)``) instead of probing attributes; a wrapper (a corridor follower, the
# context-inferring MPPI) answers for what it wraps.


@runtime_checkable
class PlansAhead(Protocol):
    """A controller that plans over a horizon (the MPPI): what it planned at its last :meth:`Controller.act`."""

    def planned_path(self) -> np.ndarray | None:
        """``(T, 4)`` robot x, y and object x, y in W along the chosen plan; None before the first plan."""
        ...

    def sampled_object_paths(self, count: int) -> np.ndarray | None:
        """``(S, T, 2)`` the object's path along the ``count`` lowest-cost sampled plans; None before the first."""
        ...

    def plan_summary(self) -> dict[str, float]:
        """Numbers about the last plan for logs and diagnostics (``best_cost``, ``mean_cost``,
        ``effective_samples``, and ``cost.NAME`` for each cost term of the chosen plan); {} before the first."""
        ...


@runtime_checkable
class UsesCorridor(Protocol):
    """A controller that pushes along a corridor between obstacles."""

    @property
    def corridor(self):
        """The :class:`~mobipush.planning.corridor.Corridor` it pushes along now; None before the first plan."""
        ...


@runtime_checkable
class BatchesEpisodes(Protocol):
    """A controller whose episodes can be planned together (:class:`mobipush.control.batched.BatchedPlanner`)."""

    def sibling(self) -> BatchesEpisodes:
        """A controller with the same model and settings and a state of its own (another episode)."""
        ...

    def prepare(self, state: PushState, goal) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``(command, None)`` when no plan is needed, else ``(None, start)``: the rollout start to plan from."""
        ...

    def finish(self, command: np.ndarray) -> np.ndarray:
        """The answer for the batch's plan's first command."""
        ...


@runtime_checkable
class ReportsEpisode(Protocol):
    """A controller that reports what it estimated or did during an episode (the context an adapting MPPI
    inferred, the cost terms its plans were made of): a record's ``controller_report``."""

    def episode_report(self) -> dict:
        """JSON-able facts about the episode so far."""
        ...


@runtime_checkable
class ReportsSettings(Protocol):
    """A controller that reports the settings that decide how it behaves, for the records."""

    def settings(self) -> dict:
        """JSON-able settings (per-episode seeds and the device left out)."""
        ...
