"""Work spread over worker processes that a Ctrl-C stops at once, keeping what has finished.

Workers ignore SIGINT: the interrupt reaches the parent (and, from a terminal, the whole process group),
the parent terminates the pool straight away instead of waiting for tasks in flight, and re-raises
:class:`KeyboardInterrupt`. What finished is whatever ``on_result`` already stored.
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterable
from multiprocessing import get_context
from typing import Any


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def interrupt_on_sigterm() -> None:
    """Make SIGTERM (``kill PID``, ``pkill``) stop this process as Ctrl-C does: a :class:`KeyboardInterrupt`,
    so :func:`parallel_map` terminates its workers and finished work is kept. Call it in a main process only."""
    signal.signal(signal.SIGTERM, _raise_interrupt)


def _init_worker(initializer: Callable[..., None] | None, initargs: tuple) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what an interrupt means
    if initializer is not None:
        initializer(*initargs)


def _call(fn_item):
    fn, index, item = fn_item
    return index, fn(item)


def parallel_map(fn: Callable[[Any], Any], items: Iterable[Any], workers: int,
                 on_result: Callable[[Any, Any], None], initializer: Callable[..., None] | None = None,
                 initargs: tuple = ()) -> None:
    """Call ``fn(item)`` for every item in ``workers`` spawned processes; ``on_result(item, result)`` runs in
    this process as each one finishes (in completion order).

    ``fn`` and the items must pickle (``fn`` a module-level function). A worker's exception is re-raised
    here after the pool is terminated; so is a KeyboardInterrupt, within a fraction of a second.
    """
    items = list(items)
    if not items:
        return
    # Workers start with SIGINT ignored (an ignored signal stays ignored across exec), so a Ctrl-C while they
    # import cannot print their tracebacks; the parent's handler is back as soon as they are spawned.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        pool = get_context("spawn").Pool(workers, initializer=_init_worker, initargs=(initializer, initargs))
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        tasks = [(fn, i, item) for i, item in enumerate(items)]
        for index, result in pool.imap_unordered(_call, tasks):
            on_result(items[index], result)
    except BaseException:
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()
