"""How many CPU threads torch uses for planning: a setting, because the default degrades badly under load.

Torch runs each matmul across all cores by default. On a robot's computer other processes share those
cores, and a parallel matmul then waits at every barrier for a thread that is not scheduled: on this
2-core machine one competing busy process took ``bench-mppi --samples 1024`` from 45 ms to 6.5 s per step
with two threads, and to 55 ms with one (README, "Fast under load"). One thread degrades gracefully (it
only shares its core), so it is the default of the controllers and of the command line.
"""

from __future__ import annotations

import os

import torch

from mobipush.errors import InputError

DEFAULT_THREADS = 1
THREADS_VARIABLE = "MOBIPUSH_THREADS"
"""Environment variable that overrides :data:`DEFAULT_THREADS` (``0``: torch's own choice, all cores)."""


def planning_threads(threads: int | None = None) -> int:
    """The thread count to use: ``threads`` if given, else ``$MOBIPUSH_THREADS``, else 1 (0 = all cores)."""
    if threads is None:
        text = os.environ.get(THREADS_VARIABLE, str(DEFAULT_THREADS))
        try:
            threads = int(text)
        except ValueError:
            raise InputError(f"{THREADS_VARIABLE}={text!r} must be an integer >= 0") from None
    if not (isinstance(threads, int) and threads >= 0):
        raise InputError(f"threads={threads!r} must be an integer >= 0 (0: all cores)")
    return threads or (os.cpu_count() or 1)


def use_threads(threads: int | None = None) -> int:
    """Set torch's intra-op thread count (process-wide) by :func:`planning_threads`; returns it."""
    n = planning_threads(threads)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    return n


AUTO = "auto"
"""The thread setting that lets :class:`EpisodeThreadPolicy` choose per episode."""


class EpisodeThreadPolicy:
    """Torch's thread count for each episode of a live controller, chosen from the step times of earlier ones.

    One thread degrades gracefully when other processes load the cores; two (or more) are faster only when the
    cores are free, and far slower when they are not (module docstring). Which holds changes while a robot runs,
    so the choice is made anew at each episode's start from what the last episode on each count measured:

    * the first episode runs on one thread; the next one tries ``max_threads`` (a probe);
    * then the count whose last episode had the lower median step time is kept, provided that its p90 met the
      ``budget`` (the 10 Hz control period); a count over budget is taken only if every count is;
    * every ``probe_every`` episodes the count not in use is tried again, since the load may have changed.

    Args:
        max_threads: the most threads to use (default: the logical cores; 1 disables the policy).
        budget: the step time every control period must meet [s].
        probe_every: episodes between probes of the count not in use.
        min_steps: steps an episode needs before its times count.
    """

    def __init__(self, max_threads: int | None = None, budget: float = 0.1, probe_every: int = 5, min_steps: int = 5):
        if budget <= 0 or probe_every < 1 or min_steps < 1:
            raise InputError(f"EpisodeThreadPolicy: budget={budget}, probe_every={probe_every} and "
                             f"min_steps={min_steps} must be positive")
        self.max_threads = max(1, max_threads or (os.cpu_count() or 1))
        self.budget, self.probe_every, self.min_steps = budget, probe_every, min_steps
        self.current = 1
        self.episodes = 0
        self._steps: list[float] = []
        self.last: dict[int, tuple[float, float]] = {}
        """Median and p90 step time [s] of the last counted episode on each thread count."""

    def record(self, seconds: float) -> None:
        """One step's time [s] on the current count."""
        self._steps.append(float(seconds))

    def choose(self) -> int:
        """Close the episode that ran (its times) and return the count for the next one."""
        if len(self._steps) >= self.min_steps:
            times = sorted(self._steps)
            self.last[self.current] = (times[len(times) // 2], times[min(len(times) - 1, int(0.9 * len(times)))])
        self._steps = []
        self.episodes += 1
        candidates = (1, self.max_threads) if self.max_threads > 1 else (1,)
        unknown = [n for n in candidates if n not in self.last]
        if unknown:
            self.current = unknown[0]
        elif self.episodes % self.probe_every == 0:
            self.current = next(n for n in candidates if n != self.current) if len(candidates) > 1 else 1
        else:
            within = [n for n in candidates if self.last[n][1] <= self.budget] or list(candidates)
            self.current = min(within, key=lambda n: (self.last[n][0], n))
        return self.current
