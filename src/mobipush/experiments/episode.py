"""One experiment episode: the Table 4.2 start of a seed in a fresh simulated world, run by the one episode
loop of :mod:`mobipush.core.episode` under the protocol of design.md section 2."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mobipush.core.episode import (
    OBSTACLE_PROTOCOL,
    EpisodeProtocol,
    EpisodeResult,
    StepObserver,
    check_heading_support,
    checked_goal,
    run_plant_episode,
)
from mobipush.core.protocols import Controller, UsesCorridor
from mobipush.core.state import InitialCondition, sample_initial_condition
from mobipush.errors import InputError
from mobipush.faults import fault_layers
from mobipush.world import Scenario, World


def protocol_for(scenario: Scenario) -> EpisodeProtocol:
    """The default protocol of a scenario: a 90 s timeout when it has obstacles."""
    return OBSTACLE_PROTOCOL if scenario.obstacles else EpisodeProtocol()


MAX_START_DRAWS = 100
"""A seed whose first this many Table 4.2 starts all collide is refused (the scene leaves no room at the start)."""


def collision_free_start(world: World, goal, seed: int) -> InitialCondition:
    """Reset ``world`` to the Table 4.2 start of ``seed``; a start where the robot or the object touches an
    obstacle is redrawn from the same seed's generator (the first draw is the plain seed's, so scenes without
    obstacles get the same starts as always)."""
    rng = np.random.default_rng(int(seed))
    for _ in range(MAX_START_DRAWS):
        init = sample_initial_condition(rng, world.spec.face_length)
        state = world.reset(goal=tuple(goal[0:2]), robot_angle=init.robot_angle, object_angle=init.object_angle,
                            contact_offset=init.contact_offset, seed=int(seed))
        if not (state.robot_collision or state.object_collision):
            return init
    raise InputError(f"seed {seed}: the first {MAX_START_DRAWS} Table 4.2 starts all touch an obstacle; "
                     "leave room around the origin")


def run_episode(controller: Controller, goal, seed: int, scenario: Scenario | None = None,
                protocol: EpisodeProtocol | None = None, name: str = "controller",
                initial_condition: InitialCondition | None = None,
                observer: StepObserver | None = None) -> EpisodeResult:
    """Run one episode from the Table 4.2 initial condition of ``seed``.

    The controller is reset with ``seed`` first, so the episode depends on the seed alone (and the same
    controller object can run episode after episode).

    Args:
        controller: any :class:`~mobipush.core.Controller`.
        goal: ``(x, y)`` [m], or a pose goal ``(x, y, yaw)`` [m, m, rad] for a controller that takes headings.
        seed: fixes the initial condition, the world's friction and noise, and the controller's sampling.
        scenario: the world (its seed is replaced by ``seed``), with its faults (:mod:`mobipush.faults`).
        protocol: stop rule (default: design.md section 2; 90 s timeout when there are obstacles).
        initial_condition: overrides the sampled Table 4.2 condition (which is redrawn while it collides,
            :func:`collision_free_start`).
        observer: sees every ``(state, command, next_state)`` of the push (a live view, a recorder).
    """
    goal = checked_goal(goal, heading=True)
    check_heading_support(controller, goal, name)
    base = scenario or Scenario()
    world = World(replace(base, seed=int(seed)))
    if initial_condition is None:
        collision_free_start(world, goal, int(seed))
    else:
        init = initial_condition
        world.reset(goal=tuple(goal[0:2]), robot_angle=init.robot_angle, object_angle=init.object_angle,
                    contact_offset=init.contact_offset, seed=int(seed))
    controller.reset(int(seed))
    plant, sensor = fault_layers(world, base.faults, int(seed))
    return run_plant_episode(plant, controller, goal, protocol or protocol_for(base), observer=observer, seed=int(seed),
                    name=name, sensor=sensor)


class FirstCorridor:
    """An episode observer that keeps the corridor the controller's corridor planner made for the object's start
    and heading (the ``controller.planner.corridor`` after the first period), to draw under the trajectory;
    ``fallback`` for a controller without one (free space).

    Attributes:
        corridor: that corridor, or ``fallback`` until the first period (or for good, without a planner).
    """

    def __init__(self, controller: Controller, fallback=None):
        self.controller, self.corridor, self._seen = controller, fallback, False

    def __call__(self, _state, _command, _next_state) -> None:
        if not self._seen:
            self._seen = True
            planned = planner_corridor(self.controller)
            self.corridor = planned if planned is not None else self.corridor


def planner_corridor(controller: Controller):
    """The corridor a :class:`~mobipush.core.protocols.UsesCorridor` controller pushes along now, or None (free
    space, or before the first plan)."""
    return controller.corridor if isinstance(controller, UsesCorridor) else None


def all_observers(*observers: StepObserver | None) -> StepObserver | None:
    """One episode observer calling each of ``observers`` that is not None, in order (None when none is)."""
    chosen = [o for o in observers if o is not None]
    if not chosen:
        return None

    def observe(state, command, next_state) -> None:
        for observer in chosen:
            observer(state, command, next_state)

    return observe
