"""Plant speed: the DLC (simulate) with the first landing's car ("contact" + "dead_time"), the tyre
car ("fiala" + "dead_time") and the full plant ("fiala" + "eps"), against bare stepSimulation of
the same world, in one process pinned to one core. Run: python bench/plant_bench.py"""
from __future__ import annotations

import json
import os
import statistics
import sys
import time

import pybullet as p

from simcar.config import SimConfig
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.tracks import load_track
from simcar.sim import simulate

PRESETS = {"contact": SimConfig(),
           "fiala+dead_time": SimConfig().replace("vehicle", tyre_model="fiala"),
           "fiala+eps": SimConfig().replace("vehicle", tyre_model="fiala").replace("actuator", model="eps")}


def bare_s(track, cfg, n_steps: int) -> float:
    with PyBulletPlant(track, cfg, track.speed_at(0.0)) as plant:
        t0 = time.perf_counter()
        for _ in range(n_steps):
            p.stepSimulation(physicsClientId=plant.client)
        return time.perf_counter() - t0


def bench_plant(reps: int = 3) -> dict:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
    track = load_track("dlc")
    out = {}
    for name, cfg in PRESETS.items():
        walls, sim_s = [], 0.0
        for _ in range(reps):
            t0 = time.perf_counter()
            run = simulate(track, cfg)
            walls.append(time.perf_counter() - t0)
            sim_s = run.metrics["duration"]
        wall = statistics.median(walls)
        bare = statistics.median(bare_s(track, cfg, int(sim_s * cfg.control.physics_hz)) for _ in range(reps))
        out[name] = {"status": run.status, "sim_s": sim_s, "wall_s": round(wall, 4),
                     "real_time_factor": round(sim_s / wall, 1), "ratio_to_bare_stepping": round(wall / bare, 2)}
    out["full_over_contact"] = round(out["fiala+eps"]["wall_s"] / out["contact"]["wall_s"], 2)
    return out


if __name__ == "__main__":
    json.dump(bench_plant(int(sys.argv[1]) if len(sys.argv) > 1 else 3), sys.stdout, indent=1)
    print()
