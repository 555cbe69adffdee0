"""Many episodes in lockstep: E simulated worlds step together and the MPPI controllers among them plan with one
rollout per period (:class:`~mobipush.control.batched.BatchedPlanner`).

Each episode is the episode of :func:`mobipush.experiments.episode.run_episode` with the same seed: the same
Table 4.2 start, world, controller reset and stop rule (the same :class:`~mobipush.core.episode.EpisodeLoop`).
With ``precision="episode"`` and K a multiple of 32 (the default 256) every record equals the unbatched one bit for
bit: CPU matmuls block rows by 32, so each episode's rows are computed as in its own rollout. For other K the
tail rows may differ in the last bits (tests bound it), and with ``precision="batch"`` (bfloat16 for the whole
batch) episodes differ by their seeds' noise; ``benchmarks/suite_throughput.py`` measures both.
Controllers other than :class:`~mobipush.control.pushing.PushingMPPI` act one by one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from mobipush.control.batched import BatchedPlanner
from mobipush.control.pushing import PushingMPPI
from mobipush.core.episode import (
    FAILED_STOP,
    EpisodeLoop,
    EpisodeProtocol,
    EpisodeResult,
    check_heading_support,
    checked_goal,
)
from mobipush.core.protocols import BatchesEpisodes, Controller
from mobipush.experiments.episode import collision_free_start, protocol_for
from mobipush.faults import fault_layers
from mobipush.world import Scenario, World


@dataclass(frozen=True)
class BatchJob:
    """One episode of a batch: its own controller object (see :func:`batch_controllers`), goal and seed."""

    controller: Controller
    goal: tuple[float, float]
    seed: int
    scenario: Scenario | None = None
    protocol: EpisodeProtocol | None = None
    name: str = "controller"


def batch_controllers(controller: Controller, count: int) -> list[Controller]:
    """``count`` controllers that behave as ``controller`` and share its model: the first is ``controller``
    itself, the others its siblings (a controller without ``sibling()`` cannot be batched and is refused)."""
    if count > 1 and not isinstance(controller, BatchesEpisodes):
        raise TypeError(f"{type(controller).__name__} has no sibling(); run its episodes one by one")
    return [controller] + [controller.sibling() for _ in range(count - 1)]


def run_batch(jobs: Sequence[BatchJob], precision: str = "episode") -> list[EpisodeResult]:
    """Run the jobs' episodes in lockstep and return their results in job order.

    Every job needs a controller object of its own (they hold an episode's state); PushingMPPI controllers that
    share a model plan together, with ``precision`` as :class:`~mobipush.control.batched.BatchedPlanner` says.
    """
    if len({id(job.controller) for job in jobs}) != len(jobs):
        raise ValueError("every job of a batch needs its own controller object (batch_controllers)")
    loops = []
    for job in jobs:
        goal = checked_goal(job.goal, heading=True)
        check_heading_support(job.controller, goal, job.name)
        base = job.scenario or Scenario()
        world = World(replace(base, seed=int(job.seed)))
        collision_free_start(world, goal, int(job.seed))
        job.controller.reset(int(job.seed))
        plant, sensor = fault_layers(world, base.faults, int(job.seed))
        loops.append(EpisodeLoop(plant, goal, job.protocol or protocol_for(base), seed=int(job.seed), name=job.name,
                                 sensor=sensor))
    groups: dict[int, list[int]] = {}
    for i, job in enumerate(jobs):
        if isinstance(job.controller, PushingMPPI):
            groups.setdefault(id(job.controller.model), []).append(i)
    planners = [({i: n for n, i in enumerate(members)}, members,
                 BatchedPlanner([jobs[i].controller for i in members], precision)) for members in groups.values()]
    planned = {i for _, members, _ in planners for i in members}
    while True:
        active = [i for i, loop in enumerate(loops) if loop.pushing]
        if not active:
            break
        commands = {}
        for slot, members, planner in planners:
            requests = [(slot[i], loops[i].observed, loops[i].goal) for i in active if i in slot]
            if requests:
                for n, command in planner.act(requests).items():
                    commands[members[n]] = command
        for i in active:
            if i not in planned:
                commands[i] = jobs[i].controller.act(loops[i].observed, loops[i].goal)
        for i in active:
            diagnostics = jobs[i].controller.diagnostics
            if diagnostics.failed:
                loops[i].end(FAILED_STOP)
            elif loops[i].protocol.stop_when_done and diagnostics.done:
                loops[i].end("done")
            else:
                loops[i].advance(commands[i])
    return [loop.finish() for loop in loops]
