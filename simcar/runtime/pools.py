"""The one way simcar runs work over processes: a ProcessPoolExecutor whose workers leave Ctrl-C to
the main process, and that cancels what has not started when the main process unwinds.

Ctrl-C in a terminal reaches every process of the group; workers that took it would each print a
KeyboardInterrupt traceback. Here they ignore SIGINT (and take SIGTERM's default: they stop), the main
process gets the KeyboardInterrupt, cancels the queued tasks, waits for the running ones (a
simulation of a few seconds) and unwinds with one line from `simcar.cli`. Every command's `--workers`
is checked here (`check_workers`), against one limit.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

from simcar.errors import SimcarError


def max_workers() -> int:
    """The most worker processes any command takes: four per core of this machine, and at least 8."""
    return max(8, 4 * (os.cpu_count() or 1))


def check_workers(workers: int) -> int:
    """`workers` when it is between 1 and `max_workers()`; else the one-line error of every `--workers`."""
    limit = max_workers()
    if not 1 <= workers <= limit:
        raise SimcarError(f"--workers {workers} must be between 1 and {limit} on this machine (4 per core, at least 8)")
    return workers


def _start_worker(initializer: Callable[..., None] | None, initargs: tuple) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if initializer is not None:
        initializer(*initargs)


def new_pool(workers: int, start_method: str | None = None, initializer: Callable[..., None] | None = None,
             initargs: tuple = ()) -> ProcessPoolExecutor:
    """A pool of `workers` processes that leave interrupts to this one; close it with `shutdown`.
    `start_method` "spawn" starts them fresh (for torch work: a forked copy of a process whose torch
    has run may hang in its thread pool); None: the platform's default (fork on Linux).
    `initializer(*initargs)` runs once in each worker as it starts (what every task needs, sent once)."""
    context = multiprocessing.get_context(start_method) if start_method else None
    return ProcessPoolExecutor(max_workers=workers, initializer=_start_worker, initargs=(initializer, initargs),
                               mp_context=context)


@contextmanager
def worker_pool(workers: int, start_method: str | None = None, initializer: Callable[..., None] | None = None,
                initargs: tuple = ()) -> Iterator[ProcessPoolExecutor]:
    """`new_pool` as a context: on any exception (Ctrl-C included) the queued tasks are cancelled."""
    pool = new_pool(workers, start_method, initializer, initargs)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
