"""Sweep backend benchmark: the Ray backend against the local process pool, same cells, same run.

The default sweep's cells for one plant variant (dead time 0.2 s: its evaluation tracks x 20/30/40 km/h
x 3 seeds = 36 cells; the collection, model and gain search are made once and linked into every run,
so only the cell stage is compared). Each timing is a whole `sweep()` call: for Ray it includes
starting and stopping the local instance (measured alone as `ray_start_stop_s`); each worker count's
two backends run back to back.
`measure_sweep()` returns a dict; `python bench/sweep_bench.py` prints it as JSON.
"""
from __future__ import annotations

import importlib.util
import json
import tempfile
import time
from pathlib import Path


def _timed_sweep(out: Path, prepared: Path, grid, backend: str, workers: int) -> float:
    from simcar.config import SimConfig
    from simcar.experiments.sweep.run import sweep
    from simcar.experiments.sweep.grid import plan
    out.mkdir(parents=True)
    for plant in prepared.glob("plant_*"):
        (out / plant.name).symlink_to(plant.resolve())
    assert plan(grid, SimConfig()).cells
    t0 = time.perf_counter()
    sweep(out, grid, SimConfig(), backend=backend, workers=workers, progress=False)
    return time.perf_counter() - t0


def measure_sweep(dead_time_s: float = 0.2) -> dict:
    from simcar.config import SimConfig
    from simcar.experiments.sweep.run import sweep
    from simcar.experiments.sweep.grid import make_grid
    grid = make_grid({"axes": {"actuator.dead_time_s": [dead_time_s]}}, SimConfig())
    n_cells = len(grid.tracks) * len(grid.speeds_kmh) * grid.seeds
    out: dict = {"grid": f"dead time {dead_time_s} s, tracks {list(grid.tracks)}, speeds {list(grid.speeds_kmh)}, "
                         f"{grid.seeds} seeds", "cells": n_cells}
    with tempfile.TemporaryDirectory(prefix="simcar-bench-sweep-") as tmp:
        root = Path(tmp)
        t0 = time.perf_counter()
        sweep(root / "prepare", grid, SimConfig(), workers=2, progress=False)   # collect, train, gains once
        out["prepare_and_first_run_s"] = round(time.perf_counter() - t0, 1)
        backends = ["local"] + (["ray"] if importlib.util.find_spec("ray") else [])
        if "ray" not in backends:
            out["ray"] = "skipped: ray is not installed (pip install 'simcar[ray]')"
        else:
            import ray
            t0 = time.perf_counter()
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
            ray.shutdown()
            out["ray_start_stop_s"] = round(time.perf_counter() - t0, 2)
        for workers in (1, 2):   # each worker count's two backends back to back: the machine's phase is shared
            for backend in backends:
                wall = _timed_sweep(root / f"{backend}_{workers}", root / "prepare", grid, backend, workers)
                out[f"{backend}_{workers}_workers_s"] = round(wall, 2)
                out[f"{backend}_{workers}_workers_cells_per_s"] = round(n_cells / wall, 3)
        for workers in (1, 2):
            if f"ray_{workers}_workers_s" in out:
                out[f"ray_over_local_{workers}_workers"] = round(out[f"ray_{workers}_workers_s"]
                                                                 / out[f"local_{workers}_workers_s"], 3)
    out["local_2_over_1_workers_speedup"] = round(out["local_1_workers_s"] / out["local_2_workers_s"], 3)
    cell_s = out["local_1_workers_s"] / n_cells
    out["scaling_note"] = (f"cells are independent and each took {cell_s:.1f} s of one core here, so each added "
                           "node of N cores should add about N x the 1-worker cells/s until the driver's per-cell "
                           "bookkeeping (one JSON line, fsync) or the shared output filesystem limits it; Ray's "
                           "cost is fixed (starting it, a worker's first import), not per cell; collections and "
                           "trainings (one per plant variant) bound a grid with few cells per variant")
    return out


if __name__ == "__main__":
    print(json.dumps(measure_sweep(), indent=1))
