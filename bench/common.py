"""Shared by the bench sections: paths, repetitions, medians, machine facts, pinning, atomic JSON."""
from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import json
import os
import platform
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

from simcar.runtime.machine import cpu_model

ROOT = Path(__file__).resolve().parent.parent
BENCH_DIR = ROOT / "bench"
RESULTS = BENCH_DIR / "results.json"
DEMO_TIMINGS = ROOT / "runs" / "demo" / "timings.json"
SECTIONS = ("simulation", "plant", "collect", "training", "predictor", "mpc", "rendering", "sweep", "world", "demo")

SIM_TRACK = "dlc"
RATIO_TARGET = 1.25
RTF_TARGET = 200.0
COLLECT_TRACKS = ("rfs_straight", "rfs_uturn", "rfs_slope")
COLLECT_RUNS_PER_TRACK = 4   # a small fixed plan: 16 runs on the four training roads
COLLECT_RATIO_TARGET = 1.8

# repetitions per section: (full, --quick)
REPS = {"simulation": (5, 3), "cli": (3, 1), "collect": (3, 1), "training": (3, 1), "predictor": (5, 2),
        "rendering": (3, 1)}

if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
if str(BENCH_DIR) not in sys.path:
    sys.path.insert(0, str(BENCH_DIR))



def median(values: list[float]) -> float:
    return float(statistics.median(values))


def median_dicts(samples: list[dict[str, Any]]) -> dict[str, Any]:
    """Per key: the median of numeric values across samples, else the first sample's value."""
    out: dict[str, Any] = {}
    for key in samples[0]:
        values = [s.get(key) for s in samples]
        numbers = [v for v in values if v is not None]
        if numbers and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in numbers):
            m = median([float(v) for v in numbers])
            out[key] = int(m) if all(isinstance(v, int) for v in numbers) and m.is_integer() else round(m, 4)
        else:
            out[key] = values[0]
    return out


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _mem_total_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2 ** 20, 1)
    except OSError:
        pass
    return None


def _loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def machine() -> dict[str, Any]:
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {
        "cpu_model": cpu_model(),
        "logical_cores": os.cpu_count(),
        "cores_available": len(affinity) if affinity is not None else os.cpu_count(),
        "memory_gib": _mem_total_gib(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": _version("numpy"),
        "torch": _version("torch"),
        "pybullet": _version("pybullet"),
        "simcar": _version("simcar"),
        "loadavg_at_start": _loadavg(),
        "sched_autogroup": _autogroup(),
    }


def _autogroup() -> bool | None:
    """With autogroup scheduling, every session shares the CPUs equally however many processes it runs:
    on a busy shared machine, a second worker then gains nothing."""
    try:
        return Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
    except OSError:
        return None


@contextlib.contextmanager
def one_core():
    """Pin this process to one core for the duration (where the OS allows it)."""
    if not hasattr(os, "sched_setaffinity"):
        yield None
        return
    before = os.sched_getaffinity(0)
    cpu = max(before)
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError:
        yield None
        return
    try:
        yield cpu
    finally:
        os.sched_setaffinity(0, before)


def atomic_write_json(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=1, default=str)
            fh.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _optional(module: str):
    """Import a bench helper lazily; None (with the reason) when it is not there."""
    try:
        return importlib.import_module(module), None
    except ModuleNotFoundError as exc:
        if exc.name == module:
            return None, f"bench/{module}.py is missing; skipped"
        raise
