"""Planning for many pushing episodes at once: one rollout of ``E x K`` samples per MPPI iteration instead of E
rollouts of K (thesis section 4.1.2's MPPI, unchanged per episode).

Each episode keeps its own :class:`~mobipush.control.pushing.PushingMPPI`: its warm start, random stream, goal
(or corridor), stop rules and diagnostics. Only the rollout, the expensive part, is shared: the samples of every
episode that needs a plan this period go through the model together, each with its own start state and with the
matmul precision a single rollout of K would use. Cost and update stay per episode.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from mobipush.control.pushing import PushingMPPI
from mobipush.errors import InputError

PRECISIONS = ("episode", "batch")
"""How a batched rollout picks its matmul precision (:class:`BatchedPlanner`)."""


class BatchedPlanner:
    """Acts for several :class:`PushingMPPI` controllers with one rollout per MPPI iteration.

    Args:
        controllers: the episodes' controllers; they must share one dynamics model and their MPPI's ``samples``,
            ``horizon`` and ``iterations``.
        precision: ``"episode"``: the matmul precision a single episode's rollout of K would use, so each plan is
            the unbatched plan bit for bit (at K = 256 on a CPU that is float32, whose cost grows with the
            samples: batching then saves only per-call overhead); ``"batch"``: the precision of the whole batch's
            size, on speed alone (bfloat16 wherever it is native and faster for the whole batch: a batch run's
            throughput has no control period to fit; about 2.5x the float32 throughput on the AMX machine), which
            rounds differently, so episodes differ from unbatched ones by the noise of their seeds.
    """

    def __init__(self, controllers: Sequence[PushingMPPI], precision: str = "episode"):
        if precision not in PRECISIONS:
            raise InputError(f"precision={precision!r}: choose one of {', '.join(PRECISIONS)}")
        self.precision = precision
        if not controllers:
            raise InputError("BatchedPlanner needs at least one controller")
        first = controllers[0]
        for c in controllers:
            if not isinstance(c, PushingMPPI):
                raise InputError(f"BatchedPlanner plans for PushingMPPI controllers, not {type(c).__name__}")
            same = (c.config.samples, c.config.horizon, c.config.iterations) == (
                first.config.samples, first.config.horizon, first.config.iterations)
            if c.model is not first.model or not same:
                raise InputError("BatchedPlanner: every controller must share the model and K, T and iterations")
        self.controllers = list(controllers)
        self._rollout = first.rollout
        self.samples = first.config.samples

    def act(self, requests: Sequence[tuple[int, object, object]]) -> dict[int, np.ndarray]:
        """Commands for ``requests`` of ``(controller index, state, goal)``: ``{index: [v, omega]}``, each what
        ``controllers[index].act(state, goal)`` would answer."""
        commands: dict[int, np.ndarray] = {}
        planning: list[tuple[int, torch.Tensor]] = []
        for index, state, goal in requests:
            controller = self.controllers[index]
            command, start = controller.prepare(state, goal)
            if command is not None:
                commands[index] = command
            else:
                planning.append((index, controller.engine.checked_state(start)))
        if planning:
            for index, command in self._plan(planning).items():
                commands[index] = self.controllers[index].finish(command)
        return commands

    @torch.inference_mode()
    def _plan(self, planning: list[tuple[int, torch.Tensor]]) -> dict[int, np.ndarray]:
        engines = {index: self.controllers[index].engine for index, _ in planning}
        starts = dict(planning)
        k = self.samples
        active = list(engines)
        last: dict[int, tuple] = {}
        for _ in range(self.controllers[planning[0][0]].config.iterations):
            drawn = {i: engines[i].sample() for i in active}
            actions = torch.cat([drawn[i][0] for i in active])
            x0 = torch.cat([starts[i].expand(k, -1) for i in active])
            episode = self.precision == "episode"
            states = self._rollout.rollout(x0, actions, precision_batch=k if episode else None, episode_samples=k,
                                           fastest=not episode)
            for i in active:
                self.controllers[i].note_plan_dtype(self._rollout.last_dtype)
            scenarios = states.shape[0] // actions.shape[0]  # rows s (E K) + e K + k for each-member rollouts
            by_scenario = states.reshape(scenarios, -1, *states.shape[1:])
            still = []
            for n, i in enumerate(active):
                part = by_scenario[:, n * k:(n + 1) * k].reshape(-1, *states.shape[1:])
                costs, weights, valid = engines[i].update(part, drawn[i][0], drawn[i][1])
                last[i] = (part, drawn[i][0], costs, weights, valid)
                if valid:
                    still.append(i)
            active = still
            if not active:
                break
        return {i: engines[i].conclude(*last[i]).command for i in engines}
