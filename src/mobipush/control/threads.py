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
