"""Where many runs go (a sweep's or a comparison's tasks): a local process pool (the default) or Ray, behind one interface.

`backend.run(fn, items)` yields `(index, result)` as each task finishes, in completion
order; a task that could not run (its worker died for good) yields the exception instead
of a result. `fn` must be a module-level function whose result depends only on its item,
so the results never depend on the backend or the number of workers.
"""
from __future__ import annotations

from concurrent.futures import as_completed
from typing import Any, Callable, Iterator, Protocol

from simcar.runtime.pools import check_workers, new_pool
from simcar.errors import SimcarError

BACKENDS = ("local", "ray")


class Backend(Protocol):
    """Where the sweep's tasks run."""

    workers: int

    def run(self, fn: Callable[[Any], Any], items: list[Any]) -> Iterator[tuple[int, Any]]:
        """Run `fn(item)` for every item; yield (index, result or the exception) as each finishes."""
        ...

    def close(self) -> None:
        """Stop the workers (a backend that joined a running cluster leaves it running)."""
        ...


class LocalBackend:
    """A ProcessPoolExecutor of `workers` processes (tasks run in this process with 1 worker)."""

    def __init__(self, workers: int):
        self.workers = workers
        self._pool = new_pool(workers) if workers > 1 else None

    def run(self, fn: Callable[[Any], Any], items: list[Any]) -> Iterator[tuple[int, Any]]:
        if self._pool is None:
            for i, item in enumerate(items):
                yield i, fn(item)
            return
        futures = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        try:
            for fut in as_completed(futures):
                exc = fut.exception()
                yield futures[fut], fut.result() if exc is None else exc
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)


def check_backend(name: str, workers: int, address: str | None = None, cpus_per_task: float = 1.0) -> None:
    """Refuse backend options that `make_backend` could not honour (one line, before any work or folder)."""
    if name not in BACKENDS:
        raise SimcarError(f"--backend {name!r} is unknown; choose one of {', '.join(BACKENDS)}")
    check_workers(workers)
    if not 0 < cpus_per_task <= 64:
        raise SimcarError(f"--cpus-per-task {cpus_per_task} must be above 0 and at most 64")
    if name == "local" and address is not None:
        raise SimcarError("--address needs --backend ray")


def make_backend(name: str, workers: int, address: str | None = None, cpus_per_task: float = 1.0) -> Backend:
    """The backend `name` with `workers` processes (Ray: CPUs of the local instance); `check_backend` first."""
    check_backend(name, workers, address, cpus_per_task)
    if name == "local":
        return LocalBackend(workers)
    from simcar.runtime.ray_backend import RayBackend   # imports ray itself, only now
    return RayBackend(workers, address, cpus_per_task)
