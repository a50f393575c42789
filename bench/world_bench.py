"""World-comparison benchmark: `simcar compare --world everyday --plants N` throughput on 1 and 2 local
workers and on Ray (2 CPUs), the same plants, seeds and runs, in one process run.

4 everyday plants x seeds 0-2 x the runs baseline, learned, mpc and mpc_adaptive on the DLC (48 runs, about
a minute on two workers: enough that the pools' start and last tasks do not decide the ratio). Each timing is a
whole `run_plants` call, the shorter of REPEATS (this machine's other load only ever adds time). Ray's
local instance is started before each call and stopped after (a cluster is started once for many
comparisons, but each command is a new driver with cold workers); that start and stop is timed apart and
also given with the call (`..._with_start`). `measure_world()` returns a dict; `python
bench/world_bench.py` prints it as JSON.
"""
from __future__ import annotations

import importlib.util
import json
import time

RUNS = ("baseline", "learned", "mpc", "mpc_adaptive")
PLANTS = [0, 1, 2, 3]
SEEDS = [0, 1, 2]
REPEATS = 2


def _timed(backend: str, workers: int) -> tuple[float, dict]:
    from simcar.config import SimConfig
    from simcar.experiments.contenders import ComparisonSpec, run_plants
    from simcar.plant.tracks import load_track
    from simcar.resources import default_model_dir
    cfg = SimConfig().replace("world", preset="everyday")
    t0 = time.perf_counter()
    out = run_plants(load_track("dlc"), cfg, ComparisonSpec(str(default_model_dir()), RUNS), PLANTS, SEEDS, workers,
                     backend)
    return time.perf_counter() - t0, out


def measure_world() -> dict:
    n = len(PLANTS) * len(SEEDS) * len(RUNS)
    result: dict = {"task": f"DLC, everyday plants {PLANTS}, seeds {SEEDS}, runs {list(RUNS)}; the shorter of "
                            f"{REPEATS} timings each", "runs": n}
    walls, outs, starts = {}, {}, []
    for backend, workers in (("local", 1), ("local", 2), ("ray", 2)):
        if backend == "ray" and not importlib.util.find_spec("ray"):
            result["ray"] = "skipped: ray is not installed (pip install 'simcar[ray]')"
            continue
        timed = []
        for _ in range(REPEATS):   # Ray: a fresh instance each time, so no call finds warm workers
            if backend == "ray":
                import ray
                t0 = time.perf_counter()
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
                start_s = time.perf_counter() - t0
            timed.append(_timed(backend, workers))
            if backend == "ray":
                t0 = time.perf_counter()
                ray.shutdown()
                starts.append(start_s + time.perf_counter() - t0)
        walls[backend, workers], outs[backend, workers] = min(t[0] for t in timed), timed[0][1]
        result[f"{backend}_{workers}_workers_s"] = round(walls[backend, workers], 2)
        result[f"{backend}_{workers}_workers_runs_per_s"] = round(n / walls[backend, workers], 3)
    if starts:
        result["ray_start_and_stop_s"] = round(min(starts), 2)
    result["local_2_over_1_workers_speedup"] = round(walls["local", 1] / walls["local", 2], 3)
    if ("ray", 2) in walls:
        result["ray_over_local_2_workers"] = round(walls["ray", 2] / walls["local", 2], 3)
        result["ray_over_local_2_workers_with_start"] = round(
            (walls["ray", 2] + result["ray_start_and_stop_s"]) / walls["local", 2], 3)
    ref = outs["local", 1]
    result["same_results_every_backend"] = all(
        float(o[p][s][r].metrics["max_abs_lateral_error"]) == float(ref[p][s][r].metrics["max_abs_lateral_error"])
        for o in outs.values() for p in PLANTS for s in SEEDS for r in RUNS)
    return result


if __name__ == "__main__":
    print(json.dumps(measure_world(), indent=1))
