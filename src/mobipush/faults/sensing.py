"""The faults between the world and the controller: what it sees (noise, dropouts, an old state) and when its
commands act (a delay). Nothing here knows the simulator: any :class:`~mobipush.core.Plant` can be wrapped.

:class:`SensorChannel` turns each true state into the state the controller is handed; :class:`DelayedPlant`
holds every command back for the latency before it reaches the plant. The episode loop scores the true states
(:class:`mobipush.core.episode.EpisodeLoop` takes the channel as its ``sensor``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace

import numpy as np

from mobipush.core.state import PushState
from mobipush.faults.config import FaultConfig
from mobipush.faults.noise import PoseNoise
from mobipush.geometry import wrap_angle

_SENSOR_STREAM = 0x5E750
"""Mixed into the episode seed for the sensing faults' random stream (apart from the world's streams)."""


def dropout_start_probability(rate: float, mean_burst: float) -> float:
    """The probability that a burst starts in a period, for a long-run fraction ``rate`` of periods without a fresh
    pose when bursts last ``L = mean_burst`` periods on average and at least one fresh pose separates two bursts:
    the gap then lasts ``1 / q`` periods on average, ``rate = L / (L + 1 / q)``, so ``q = rate / (L (1 - rate))``
    (capped at 1: a rate above ``L / (L + 1)`` cannot be had with such bursts)."""
    if rate <= 0:
        return 0.0
    return min(1.0, rate / (mean_burst * (1.0 - rate)))


class SensorChannel:
    """The state a controller sees under the sensing faults of a :class:`FaultConfig`.

    Per control period, in this order: the state ``latency`` seconds old is looked up (linear between the
    recorded periods for fractions of a period; the start state before the episode began); a dropout period
    hands over the last delivered pose again, otherwise a fresh pose gets Gaussian noise; the state is stamped
    with the current ``time`` and its ``age`` (now minus the time the pose was taken).

    Args:
        faults: only ``pose_noise``, ``dropout`` and ``latency`` are used here.
        seed: the episode's seed (the channel's stream is its own).
        dt: the control period [s].
    """

    def __init__(self, faults: FaultConfig, seed: int, dt: float):
        self.faults, self.dt = faults, dt
        self._rng = np.random.default_rng([int(seed), _SENSOR_STREAM])
        self.latency = faults.latency or 0.0
        if faults.dropout is not None:
            rate, burst = faults.dropout
            self._max_burst = max(1, int(round(burst / dt)))
            self._start_p = dropout_start_probability(rate, 0.5 * (1 + self._max_burst))
        else:
            self._max_burst, self._start_p = 0, 0.0
        self._history: deque[PushState] = deque()
        self._delivered: PushState | None = None
        self._burst_left = 0
        self._after_burst = False
        self.dropped = 0
        self.periods = 0

    def start(self, state: PushState) -> PushState:
        """The first state of an episode (never dropped); returns what the controller sees."""
        self._history.clear()
        self._history.append(state)
        self._burst_left, self.dropped, self.periods = 0, 0, 0
        self._after_burst = False
        self._delivered = self._noisy(self._delayed(state.time))
        return self._handed(state.time)

    def observe(self, state: PushState) -> PushState:
        """The controller's view after a period that ended in the true ``state``."""
        if self._delivered is None:
            return self.start(state)
        self._history.append(state)
        keep = int(math.ceil(self.latency / self.dt)) + 2
        while len(self._history) > keep:
            self._history.popleft()
        self.periods += 1
        if self._drops():
            self.dropped += 1
        else:
            self._delivered = self._noisy(self._delayed(state.time))
        return self._handed(state.time)

    # ------------------------------------------------------------------ internals
    def _drops(self) -> bool:
        if self._burst_left > 0:
            self._burst_left -= 1
            self._after_burst = self._burst_left == 0
            return True
        if self._after_burst:  # a fresh pose between two bursts
            self._after_burst = False
            return False
        if self._start_p > 0 and self._rng.random() < self._start_p:
            self._burst_left = int(self._rng.integers(1, self._max_burst + 1)) - 1
            self._after_burst = self._burst_left == 0
            return True
        return False

    def _handed(self, now: float) -> PushState:
        assert self._delivered is not None
        return replace(self._delivered, time=now, age=max(0.0, round(now - self._delivered.time, 10)))

    def _delayed(self, now: float) -> PushState:
        """The true state at ``now - latency`` (the pose's time is its ``time``)."""
        when = now - self.latency
        history = self._history
        if when <= history[0].time + 1e-12:
            return replace(history[0], time=min(history[0].time, when) if self.latency else history[0].time)
        for before, after in zip(list(history)[:-1], list(history)[1:]):
            if before.time - 1e-12 <= when <= after.time + 1e-12:
                span = after.time - before.time
                w = 0.0 if span <= 0 else (when - before.time) / span
                return _interpolate(before, after, min(max(w, 0.0), 1.0), when)
        return replace(history[-1])

    def _noisy(self, state: PushState) -> PushState:
        if self.faults.pose_noise is None:
            return state
        robot, obj = state.robot.copy(), state.object.copy()
        PoseNoise.from_degrees(*self.faults.pose_noise).apply(self._rng, robot, obj)
        return replace(state, robot=robot, object=obj)


def _interpolate(a: PushState, b: PushState, w: float, time: float) -> PushState:
    """The state a fraction ``w`` of the way from ``a`` to ``b`` (angles along the shorter way; flags of the
    nearer state)."""
    def blend(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = x + w * (y - x)
        out[2] = wrap_angle(x[2] + w * wrap_angle(y[2] - x[2]))
        return out

    near = a if w < 0.5 else b
    return replace(near, robot=blend(a.robot, b.robot), object=blend(a.object, b.object), time=time)


class DelayedPlant:
    """A plant whose commands act ``delay`` seconds after they are sent (the actuation half of ``latency``).

    Until the first command arrives the robot gets zero. A delay that is not a whole number of periods switches
    the command inside the period (at the nearest physics step), so the plant needs ``advance(command,
    substeps)``, ``substeps`` and ``sim_dt`` (:class:`mobipush.world.World` has them); whole periods need only
    ``step``.
    """

    def __init__(self, plant, delay: float):
        if not (math.isfinite(delay) and delay >= 0):
            raise ValueError(f"delay={delay} must be >= 0")
        self.plant, self.delay = plant, float(delay)
        self._queue: deque[tuple[float, np.ndarray]] = deque()
        self._active = np.zeros(2)

    @property
    def control_dt(self) -> float:
        return self.plant.control_dt

    @property
    def limits(self):
        return self.plant.limits

    @property
    def state(self) -> PushState:
        return self.plant.state

    def reset(self, goal, **placement) -> PushState:
        self._queue.clear()
        self._active = np.zeros(2)
        return self.plant.reset(goal, **placement)

    def step(self, command) -> PushState:
        now = self.plant.state.time
        self._queue.append((now + self.delay, np.asarray(command, dtype=float).copy()))
        dt = self.control_dt
        if not hasattr(self.plant, "advance"):
            while self._queue and self._queue[0][0] <= now + 1e-9:
                self._active = self._queue.popleft()[1]
            return self.plant.step(self._active)
        total = int(self.plant.substeps)
        sim_dt = dt / total
        done = 0
        state = self.plant.state
        while self._queue and self._queue[0][0] < now + dt - 0.5 * sim_dt:
            switch = min(max(int(round((self._queue[0][0] - now) / sim_dt)), done), total)
            if switch > done:
                state = self.plant.advance(self._active, switch - done)
                done = switch
            self._active = self._queue.popleft()[1]
        if done < total:
            state = self.plant.advance(self._active, total - done)
        return state
