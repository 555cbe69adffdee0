"""One experiment episode: the Table 4.2 start of a seed in a fresh simulated world, run by the one episode
loop of :mod:`mobipush.core.episode` under the protocol of design.md section 2."""

from __future__ import annotations

from dataclasses import replace

from mobipush.core.episode import (  # noqa: F401  (re-exported: the protocol's names as before)
    OBSTACLE_PROTOCOL,
    EpisodeProtocol,
    EpisodeResult,
    checked_goal,
    path_length,
    pushing_time,
)
from mobipush.core.episode import run_episode as run_loop
from mobipush.core.protocols import Controller
from mobipush.core.state import InitialCondition, sample_initial_condition
from mobipush.world import Scenario, World


def protocol_for(scenario: Scenario) -> EpisodeProtocol:
    """The default protocol of a scenario: a 90 s timeout when it has obstacles."""
    return OBSTACLE_PROTOCOL if scenario.obstacles else EpisodeProtocol()


def run_episode(controller: Controller, goal, seed: int, scenario: Scenario | None = None,
                protocol: EpisodeProtocol | None = None, name: str = "controller",
                initial_condition: InitialCondition | None = None) -> EpisodeResult:
    """Run one episode from the Table 4.2 initial condition of ``seed``.

    The controller is reset with ``seed`` first, so the episode depends on the seed alone (and the same
    controller object can run episode after episode).

    Args:
        controller: any :class:`~mobipush.core.Controller`.
        goal: ``(x, y)`` [m].
        seed: fixes the initial condition, the world's friction and noise, and the controller's sampling.
        scenario: the world (its seed is replaced by ``seed``).
        protocol: stop rule (default: design.md section 2; 90 s timeout when there are obstacles).
        initial_condition: overrides the sampled Table 4.2 condition.
    """
    goal = checked_goal(goal)
    base = scenario or Scenario()
    world = World(replace(base, seed=int(seed)))
    init = initial_condition or sample_initial_condition(int(seed), world.spec.face_length)
    world.reset(goal=tuple(goal), robot_angle=init.robot_angle, object_angle=init.object_angle,
                contact_offset=init.contact_offset, seed=int(seed))
    controller.reset(int(seed))
    return run_loop(world, controller, goal, protocol or protocol_for(base), seed=int(seed), name=name)
