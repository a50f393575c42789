"""A set of logs that analysis and learning can use together.

`load_logs` expands folders, reads every log with the columns a stage needs,
refuses NaN/inf in them, and checks that all logs share one sample period.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from simcar.errors import SimcarError
from simcar.logs import Log, check_finite, find_logs, read_log

PERIOD_TOLERANCE_S = 1e-9
"""Two sample periods closer than this are the same period."""


def load_logs(paths: list[str | Path], columns: tuple[str, ...] | list[str], min_rows: int = 2) -> list[Log]:
    """Read the logs under `paths`; each must hold finite `columns` and at least `min_rows` rows."""
    columns = tuple(dict.fromkeys(columns))
    logs = [read_log(p, required=("t",) + columns) for p in find_logs(list(paths))]
    for log in logs:
        check_finite(log, columns)
        if len(log) < min_rows:
            raise SimcarError(f"log {log.path} has {len(log)} rows, fewer than the {min_rows} needed "
                              "(taps + horizon + split); use longer runs or fewer --taps")
    common_period_s(logs)
    return logs


def common_period_s(logs: list[Log]) -> float:
    """The one sample period of all logs; mixing periods is an error."""
    periods = {log.path: log.sample_period_s for log in logs}
    first = next(iter(periods.values()))
    mixed = [p for p, v in periods.items() if abs(v - first) > PERIOD_TOLERANCE_S]
    if mixed:
        raise SimcarError(f"logs mix sample periods ({first} s and {periods[mixed[0]]} s in {mixed[0]}); "
                          "pass logs from one control rate only")
    return float(first)


def log_fingerprint(log: Log, columns: tuple[str, ...] | list[str]) -> str:
    """SHA-256 over the named columns' float64 bytes and the sample period: same data, same hash."""
    h = hashlib.sha256()
    h.update(repr(round(log.sample_period_s, 12)).encode())
    for name in columns:
        h.update(name.encode())
        h.update(np.ascontiguousarray(log.columns[name], dtype="<f8").tobytes())
    return h.hexdigest()


def logs_fingerprint(fingerprints: list[str]) -> str:
    """One hash for a set of logs (order does not matter)."""
    return hashlib.sha256("".join(sorted(fingerprints)).encode()).hexdigest()
