"""The one way simcar runs work over processes: a ProcessPoolExecutor whose workers leave Ctrl-C to
the main process, and that cancels what has not started when the main process unwinds.

Ctrl-C in a terminal reaches every process of the group; workers that took it would each print a
KeyboardInterrupt traceback. Here they ignore SIGINT (and take SIGTERM's default: they stop), the main
process gets the KeyboardInterrupt, cancels the queued tasks, waits for the running ones (a
simulation of a few seconds) and unwinds with one line from `simcar.cli`.
"""
from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager


def _quiet_worker() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def new_pool(workers: int, start_method: str | None = None) -> ProcessPoolExecutor:
    """A pool of `workers` processes that leave interrupts to this one; close it with `shutdown`.
    `start_method` "spawn" starts them fresh (for torch work: a forked copy of a process whose torch
    has run may hang in its thread pool); None: the platform's default (fork on Linux)."""
    context = multiprocessing.get_context(start_method) if start_method else None
    return ProcessPoolExecutor(max_workers=workers, initializer=_quiet_worker, mp_context=context)


@contextmanager
def worker_pool(workers: int, start_method: str | None = None) -> Iterator[ProcessPoolExecutor]:
    """`new_pool` as a context: on any exception (Ctrl-C included) the queued tasks are cancelled."""
    pool = new_pool(workers, start_method)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
