"""Ray as the distributed backend of the suite runner: a Ray actor per worker builds its controllers once (a
:class:`~mobipush.experiments.execution.ControllerCache`) and runs chunks of episodes; their records stream back
into the same resumable episode files as with the local backend, in completion order.

``address=None`` starts a local Ray instance for the run (``workers`` CPUs) and stops it afterwards; an address
(``ray://host:10001``, ``auto``) joins an existing cluster, whose machines need mobipush installed. Ctrl-C stops
the run: what finished is on disk, the actors are killed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch

from mobipush.core.ray_pool import ray_session, ray_stream
from mobipush.experiments.execution import RUNNER_THREADS, ControllerCache, run_chunk
from mobipush.experiments.suites import SuiteConfig


class SuiteWorker:
    """The Ray actor: one suite's controllers, built once, and the chunks it is given."""

    def __init__(self, suite: SuiteConfig, device: str = "cpu"):
        torch.set_num_threads(RUNNER_THREADS)  # one core per worker, as the local backend's processes
        self.suite = suite
        self.cache = ControllerCache(suite, device=device)

    def run(self, chunk: list, precision: str) -> list[dict]:
        return run_chunk(self.suite, chunk, precision, self.cache)


def ray_map(suite: SuiteConfig, chunks: Sequence[list], precision: str, workers: int,
            on_result: Callable[[list, list[dict]], None], address: str | None = None, device: str = "cpu") -> None:
    """Run the chunks on ``workers`` Ray actors; ``on_result(chunk, records)`` here as each finishes."""
    if not chunks:
        return
    with ray_session(workers, address) as ray:
        actor_class = ray.remote(num_cpus=1)(SuiteWorker)
        actors = [actor_class.remote(suite, device) for _ in range(max(1, min(workers, len(chunks))))]
        ray_stream(ray, lambda slot, chunk: actors[slot].run.remote(chunk, precision), chunks, len(actors), on_result)
