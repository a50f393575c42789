"""Sweep and comparison tasks as Ray tasks: on a local Ray instance or on an existing cluster.

Without an address Ray starts here with `workers` CPUs and no dashboard; with one
(`ray start --head` printed it) the driver joins that cluster. A Ray instance already
initialised in this process is used as it is and left running. Each task asks for
`cpus_per_task` CPUs and is retried up to MAX_RETRIES times when its worker dies.
"""
from __future__ import annotations

from typing import Any, Callable, Iterator

from simcar.errors import SimcarError

MAX_RETRIES = 3


def _call(fn: Callable[[Any], Any], item: Any) -> Any:
    return fn(item)


class RayBackend:
    """simcar.runtime.backends.Backend on Ray."""

    def __init__(self, workers: int, address: str | None = None, cpus_per_task: float = 1.0):
        self.workers = workers
        try:
            import ray
        except ImportError:
            raise SimcarError("--backend ray needs the 'ray' extra: pip install 'simcar[ray]'") from None
        self._ray = ray
        self._owned = not ray.is_initialized()
        if self._owned:
            try:
                if address:
                    ray.init(address=address, log_to_driver=False)
                else:
                    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            except ConnectionError as exc:
                raise SimcarError(f"cannot join the Ray cluster at {address} ({exc}); start it with "
                                  "`ray start --head` and pass the address it prints") from None
        self._task = ray.remote(_call).options(num_cpus=cpus_per_task, max_retries=MAX_RETRIES)

    def run(self, fn: Callable[[Any], Any], items: list[Any]) -> Iterator[tuple[int, Any]]:
        ray = self._ray
        index = {self._task.remote(fn, item): i for i, item in enumerate(items)}
        pending = list(index)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    try:
                        yield index[ref], ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        yield index[ref], exc
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._owned:
            self._ray.shutdown()
