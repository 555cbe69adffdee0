"""Ray, when a command runs on it (``--backend ray``): one session per run and a task map that streams results
back in completion order. Ray is imported only here, and only when asked for."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from mobipush.errors import InputError


def import_ray():
    """The ``ray`` module; InputError saying how to install it when it is missing."""
    try:
        import ray
    except ImportError:
        raise InputError("--backend ray needs Ray: pip install 'mobipush[ray]'") from None
    return ray


@contextmanager
def ray_session(workers: int, address: str | None = None) -> Iterator[Any]:
    """A Ray session for one run: joins the cluster at ``address`` (``ray://HOST:10001``, ``auto``), or starts
    a local instance with ``workers`` CPUs and stops it at the end (also after Ctrl-C or an error). An already
    initialised Ray is used as it is and left running."""
    ray = import_ray()
    os.environ.setdefault("RAY_ACCEL_ENV_VAR_OVERRIDE_ON_ZERO", "0")  # no GPU env rewriting, no warning about it
    started_here = not ray.is_initialized()
    if started_here:
        options = {"address": address} if address else {"num_cpus": max(int(workers), 1)}
        ray.init(include_dashboard=False, log_to_driver=False, configure_logging=False, **options)
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()


def ray_stream(ray, submit: Callable[[int, Any], Any], items: Sequence[Any], slots: int,
               on_result: Callable[[Any, Any], None]) -> None:
    """Keep ``slots`` Ray calls in flight: ``submit(slot, item)`` starts one (a task, or a call on the actor of
    that slot) and returns its object ref; ``on_result(item, result)`` runs here as each finishes, and the slot
    it frees takes the next item."""
    queue = list(items)
    pending: dict[Any, tuple[int, Any]] = {}
    for slot in range(min(max(int(slots), 1), len(queue))):
        item = queue.pop(0)
        pending[submit(slot, item)] = (slot, item)
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        slot, item = pending.pop(ready[0])
        on_result(item, ray.get(ready[0]))
        if queue:
            following = queue.pop(0)
            pending[submit(slot, following)] = (slot, following)


def ray_task_map(fn: Callable[[Any], Any], items: Iterable[Any], workers: int,
                 on_result: Callable[[Any, Any], None], address: str | None = None) -> None:
    """``fn(item)`` for every item as Ray tasks (one CPU each, at most ``workers`` in flight);
    ``on_result(item, result)`` here as each finishes. ``fn`` must be a module-level function."""
    items = list(items)
    if not items:
        return
    with ray_session(workers, address) as ray:
        task = ray.remote(num_cpus=1)(fn)
        ray_stream(ray, lambda _slot, item: task.remote(item), items, workers, on_result)
