"""Section 2: collect throughput with 1 and 2 workers on the same plan."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

from common import COLLECT_RATIO_TARGET, COLLECT_RUNS_PER_TRACK, COLLECT_TRACKS, REPS, ROOT, _loadavg, median

_COLLECT_CHILD = """
import json, sys, tempfile, time
from pathlib import Path
from simcar.experiments.collect import collect
from simcar.config import SimConfig
tracks, runs, workers = json.loads(sys.argv[1])
with tempfile.TemporaryDirectory(prefix="simcar-bench-collect-") as tmp:
    t0 = time.perf_counter()
    manifest = collect(Path(tmp) / "c", tracks, runs, SimConfig(), workers=workers, progress=False)
    wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "runs": len(manifest["runs"]), "total_rows": manifest["total_rows"]}))
"""


def _collect_once(workers: int) -> tuple[float, dict[str, Any]]:
    """Time collect() in a fresh interpreter (as `simcar collect` runs: nothing inherited from this
    process's own simulations), interpreter start-up excluded."""
    arg = json.dumps([list(COLLECT_TRACKS), COLLECT_RUNS_PER_TRACK, workers])
    proc = subprocess.run([sys.executable, "-c", _COLLECT_CHILD, arg], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"collect --workers {workers} failed: {proc.stderr.strip().splitlines()[-1:]}")
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    return data["wall_s"], data


def bench_collect(quick: bool) -> dict[str, Any]:
    reps = REPS["collect"][quick]
    out: dict[str, Any] = {"tracks": list(COLLECT_TRACKS), "runs_per_track": COLLECT_RUNS_PER_TRACK,
                           "repetitions": reps}
    walls: dict[int, list[float]] = {1: [], 2: []}
    manifests: dict[int, dict[str, Any]] = {}
    for _ in range(reps):   # interleaved, so a change in the machine's load hits both alike
        for workers in (1, 2):
            wall, manifests[workers] = _collect_once(workers)
            walls[workers].append(wall)
    for workers in (1, 2):
        wall, manifest = median(walls[workers]), manifests[workers]
        runs = manifest["runs"]
        out[f"workers_{workers}"] = {"wall_s": round(wall, 3), "runs": runs, "samples": manifest["total_rows"],
                                     "runs_per_s": round(runs / wall, 3),
                                     "samples_per_s": round(manifest["total_rows"] / wall, 1),
                                     "samples_wall_s": [round(w, 3) for w in walls[workers]]}
    ratio = out["workers_2"]["samples_per_s"] / out["workers_1"]["samples_per_s"]
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = _loadavg()
    out.update(throughput_ratio=round(ratio, 3), target_ratio_min=COLLECT_RATIO_TARGET,
               meets_target=ratio >= COLLECT_RATIO_TARGET, cores_available=cores, loadavg_after=load)
    if load and cores and load[0] > cores - 0.5:
        out["note"] = (f"the machine was busy (load {load[0]} on {cores} cores): the workers competed with "
                       "other processes, so the ratio understates what 2 free cores give")
    return out
