"""`make bench`: every speed figure of the project, printed as a table and written to
bench/results.json (atomically).

Sections (each figure the median of several repetitions):

1. simulation: `simulate()` on the DLC (what `simcar drive --track dlc` runs) against bare
   `stepSimulation` on the same world, car, time step and number of physics steps, pinned to one
   core: real-time factors and their ratio (issue 2 targets: within 25 % of bare, >= 200x real time);
   plant: the full plant (Fiala tyres + EPS) against the first landing's car and bare stepping,
   and where its time goes (bench/plant_bench.py; issue 13 targets: >= 80x real time, <= 1.5x);
2. collect: throughput of `collect` with 1 and 2 workers on the same small plan (target ratio >= 1.8);
3. training: vectorised vs looped ensemble training (bench/train_bench.py);
4. predictor: per-tick latency NumPy (with and without the members' spread) vs torch
   (bench/predictor_bench.py; target <= 10 us with the spread); mpc: the delay-aware MPC's time per
   tick on the DLC (bench/mpc_bench.py; target <= 2 ms);
5. rendering: EGL and TinyRenderer frames per second (bench/render_bench.py);
6. sweep and world: the sweep's and `compare --world --plants`' throughput on 1 and 2 workers and on Ray
   (bench/sweep_bench.py, bench/world_bench.py; targets >= 1.8x on 2 workers, Ray <= 1.2x the local pool);
7. demo: wall time per stage, from runs/demo/timings.json.

A section whose helper is missing or fails is recorded with a note and the rest still runs.

    python bench/run.py            # full repetitions
    python bench/run.py --quick    # fewer repetitions, no full DLC comparison video
    python bench/run.py --only simulation collect   # re-measure these, keep the rest of the file
"""
from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import json
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any, Callable

from common import RESULTS, ROOT, SECTIONS, _loadavg, _optional, atomic_write_json, machine
from collect_bench import bench_collect
from plant_bench import bench_plant
from sections import bench_demo, bench_predictor, bench_rendering, bench_training
from simulation_bench import bench_simulation
from table import table

BENCHES: dict[str, Callable[[bool], dict[str, Any]]] = {
    "simulation": bench_simulation, "plant": bench_plant, "collect": bench_collect, "training": bench_training,
    "predictor": bench_predictor, "rendering": bench_rendering, "demo": bench_demo,
    "mpc": lambda quick: _optional("mpc_bench")[0].measure_mpc(),   # bench/mpc_bench.py
    "sweep": lambda quick: _optional("sweep_bench")[0].measure_sweep(),   # bench/sweep_bench.py
    "world": lambda quick: _optional("world_bench")[0].measure_world(),   # bench/world_bench.py
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a minute or two)")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, metavar="SECTION",
                        help=f"run only these sections ({', '.join(SECTIONS)})")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results file (default bench/results.json)")
    args = parser.parse_args(argv)
    os.chdir(ROOT)   # the helpers read data/collect and models/ relative to the repository
    now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    results: dict[str, Any] = {}
    if args.only and args.out.exists():   # --only updates those sections of an existing file
        with contextlib.suppress(json.JSONDecodeError, OSError):
            results = json.loads(args.out.read_text())
    results.update(created_utc=now, quick=args.quick, machine=machine())
    started = time.perf_counter()
    for name in args.only or SECTIONS:
        print(f"bench: {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        try:
            results[name] = BENCHES[name](args.quick)
        except Exception as exc:   # one broken section must not lose the others
            results[name] = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()[-2000:]}
        results[name]["bench_wall_s"] = round(time.perf_counter() - t0, 1)
        results[name]["measured_utc"] = now
        results[name]["quick"] = args.quick
    results["machine"]["loadavg_at_end"] = _loadavg()
    results["bench_wall_s"] = round(time.perf_counter() - started, 1)
    atomic_write_json(args.out, results)
    m = results["machine"]
    print(f"{m['cpu_model']}, {m['cores_available']}/{m['logical_cores']} cores, python {m['python']}, "
          f"numpy {m['numpy']}, torch {m['torch']}, pybullet {m['pybullet']}, load {m['loadavg_at_start']}")
    print(table(results))
    print(f"wrote {args.out} ({results['bench_wall_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
