"""Section "plant": the DLC (simulate) with the first landing's car ("contact" + "dead_time"), the tyre
car ("fiala" + "dead_time"), the rigid full plant ("fiala" + "eps" on the sphere wheels,
examples/rigid_car.toml) and the full plant (the default config: the raycast car), against bare
stepSimulation of the same world, in one process pinned to one core; and where the full plant's
time goes (cProfile, by function); and the floor of the raycast car's PyBullet calls alone (api_floor_s).
Targets (issue 13): the full plant >= 80x real time and at most 1.5x the friction-only car's wall time;
(issue 27) <= 1.6x bare stepping and >= 150x real time. Run alone: python bench/plant_bench.py"""
from __future__ import annotations

import cProfile
import json
import os
import pstats
import statistics
import sys
import time

import pybullet as p

from common import ROOT
from simcar.config import SimConfig, load_config
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.tracks import load_track
from simcar.sim import simulate

RTF_TARGET_FULL = 80.0
COST_TARGET_FULL_OVER_CONTACT = 1.5
FIRST_LANDING = load_config(ROOT / "examples" / "first_landing_plant.toml")
PRESETS = {"contact": FIRST_LANDING,
           "fiala+dead_time": FIRST_LANDING.replace("vehicle", tyre_model="fiala"),
           "rigid fiala+eps": load_config(ROOT / "examples" / "rigid_car.toml"),
           "fiala+eps": SimConfig()}
WHERE = {"stepSimulation (Bullet)": ("stepSimulation",),
         "tyre forces (Python)": ("_rigid_step", "step"),
         "rays (rayTestBatch)": ("rayTestBatch",),
         "link states + applyExternalForce": ("getLinkStates", "applyExternalForce"),
         "contact normal loads": ("_read_contacts", "getContactPoints"),
         "EPS column": ("eps.py",),
         "steering joints": ("steer_to_column", "setJointMotorControlArray", "ackermann_angles")}
"""Groups of profiled functions (by name, or by file for the EPS), self time only."""


def bare_s(track, cfg, n_steps: int) -> float:
    with PyBulletPlant(track, cfg, track.speed_at(0.0)) as plant:
        t0 = time.perf_counter()
        for _ in range(n_steps):
            p.stepSimulation(physicsClientId=plant.client)
        return time.perf_counter() - t0


def api_floor_s(track, cfg, n_steps: int) -> float:
    """The raycast car's PyBullet calls per physics step with none of its Python arithmetic: one
    getLinkStates of five links (velocities, forward kinematics), one rayTestBatch of four rays, four
    applyExternalForce and stepSimulation. What a per-wheel Python plant on PyBullet cannot go below."""
    with PyBulletPlant(track, cfg, track.speed_at(0.0)) as plant:
        c, body, gear = plant.client, plant.vehicle.body, plant.vehicle.gear
        links, starts = gear.state_links, [(0.0, 0.0, 1.0)] * 4
        ends, force, frame = [(0.0, 0.0, -1.0)] * 4, (0.0, 0.0, 1.0), p.WORLD_FRAME
        t0 = time.perf_counter()
        for _ in range(n_steps):
            p.getLinkStates(body, links, 1, 1, physicsClientId=c)
            p.rayTestBatch(starts, ends, collisionFilterMask=3, physicsClientId=c)
            for _ in range(4):
                p.applyExternalForce(body, -1, force, (0.0, 0.0, 0.0), frame, physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
        return time.perf_counter() - t0


def where_time_goes(track, cfg) -> dict[str, float]:
    """Self time per group as a share of one profiled run (the profiler's own cost inflates Python)."""
    prof = cProfile.Profile()
    prof.enable()
    simulate(track, cfg)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())
    shares = {}
    for group, names in WHERE.items():
        t = sum(v[2] for (path, _, fn), v in stats.items()
                if any(fn in (n, f"<built-in method pybullet.{n}>") or (n.endswith(".py") and path.endswith(n))
                       for n in names))
        shares[group] = round(t / total, 3)
    shares["the rest (control, logging, Python glue)"] = round(1.0 - sum(shares.values()), 3)
    return shares


def bench_plant(quick: bool = False) -> dict:
    reps = 2 if quick else 5
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
    track = load_track("dlc")
    out = {}
    for name, cfg in PRESETS.items():
        walls, sim_s, run = [], 0.0, None
        for _ in range(reps):
            t0 = time.perf_counter()
            run = simulate(track, cfg)
            walls.append(time.perf_counter() - t0)
            sim_s = run.metrics["duration"]
        wall = statistics.median(walls)
        bare = statistics.median(bare_s(track, cfg, int(sim_s * cfg.control.physics_hz)) for _ in range(reps))
        out[name] = {"status": run.status, "sim_s": sim_s, "wall_s": round(wall, 4),
                     "real_time_factor": round(sim_s / wall, 1), "ratio_to_bare_stepping": round(wall / bare, 2)}
    full = out["fiala+eps"]
    steps = int(full["sim_s"] * PRESETS["fiala+eps"].control.physics_hz)
    floor = statistics.median(api_floor_s(track, PRESETS["fiala+eps"], steps) for _ in range(reps))
    bare = full["wall_s"] / full["ratio_to_bare_stepping"]
    full["api_floor_ratio_to_bare_stepping"] = round(floor / bare, 2)
    full["us_per_physics_step"] = round(1e6 * full["wall_s"] / steps, 1)
    full["api_floor_us_per_physics_step"] = round(1e6 * floor / steps, 1)
    out["full_over_contact"] = round(out["fiala+eps"]["wall_s"] / out["contact"]["wall_s"], 2)
    out["targets"] = {"real_time_factor_full": RTF_TARGET_FULL, "full_over_contact": COST_TARGET_FULL_OVER_CONTACT,
                      "full_over_bare_issue_27": 1.6, "real_time_factor_full_issue_27": 150.0}
    out["full_plant_time_shares"] = where_time_goes(track, PRESETS["fiala+eps"])
    return out


if __name__ == "__main__":
    json.dump(bench_plant("--quick" in sys.argv), sys.stdout, indent=1)
    print()
