"""Section 1: `simulate()` on the DLC against bare stepping of the same world, pinned to one core."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from typing import Any

from common import RATIO_TARGET, REPS, ROOT, RTF_TARGET, SIM_TRACK, median, one_core


def _previous_default():
    from simcar.config import SimConfig
    return SimConfig().replace("control", physics_hz=240.0, solver_substeps=1)


def _bare_stepping(track, cfg, n_steps: int) -> dict[str, float]:
    """The same world, car and time step as simulate(), stepped n_steps times with nothing in between."""
    import pybullet as p

    from simcar.plant.pybullet_plant import PyBulletPlant

    c0 = time.process_time()
    t0 = time.perf_counter()
    with PyBulletPlant(track, cfg, track.speed_at(0.0)) as plant:
        client = plant.client
        t1 = time.perf_counter()
        step = p.stepSimulation
        for _ in range(n_steps):
            step(physicsClientId=client)
        t2 = time.perf_counter()
    t3 = time.perf_counter()
    return {"setup_s": t1 - t0, "step_s": t2 - t1, "total_s": t3 - t0, "cpu_s": time.process_time() - c0}


def _time_inside_stepping(track, cfg) -> tuple[float, float]:
    """(wall of one simulate, wall spent inside its own stepSimulation calls): the engine's
    cost of the very motion the run makes, against which simcar's Python is overhead."""
    import pybullet as p

    from simcar.sim import simulate

    original = p.stepSimulation
    inside = [0.0]

    def timed(**kwargs):
        t0 = time.perf_counter()
        original(**kwargs)
        inside[0] += time.perf_counter() - t0

    p.stepSimulation = timed
    try:
        t0 = time.perf_counter()
        simulate(track, cfg)
        return time.perf_counter() - t0, inside[0]
    finally:
        p.stepSimulation = original


def bench_simulation(quick: bool) -> dict[str, Any]:
    from simcar.config import SimConfig
    from simcar.sim import simulate
    from simcar.plant.tracks import load_track

    reps = REPS["simulation"][quick]
    track = load_track(SIM_TRACK)
    cfg = SimConfig()
    n_sub = cfg.physics_steps_per_tick
    sim_walls, sim_cpus, bare = [], [], []
    with one_core() as cpu:
        simulate(track, cfg)   # warm-up: imports, URDF cache, allocator
        for _ in range(reps):
            c0 = time.process_time()
            t0 = time.perf_counter()
            run = simulate(track, cfg)
            sim_walls.append(time.perf_counter() - t0)
            sim_cpus.append(time.process_time() - c0)
            ticks = len(run.columns["t"])
            n_steps = (ticks - 1) * n_sub   # the loop steps physics after every tick but the last
            bare.append(_bare_stepping(track, cfg, n_steps))
        split = [_time_inside_stepping(track, cfg) for _ in range(reps)]
        old_walls = []
        for _ in range(reps):   # the same run at the rate the default was before the convergence study
            t0 = time.perf_counter()
            simulate(track, _previous_default())
            old_walls.append(time.perf_counter() - t0)
    sim_s = (ticks - 1) * cfg.control.control_period_s
    sim_wall = median(sim_walls)
    bare_total = median([b["total_s"] for b in bare])
    bare_step = median([b["step_s"] for b in bare])
    setup = median([b["setup_s"] for b in bare])
    loop_wall = max(sim_wall - setup, 1e-9)
    ratio = sim_wall / bare_total
    result = {
        "track": SIM_TRACK, "status": run.status, "repetitions": reps, "pinned_cpu": cpu,
        "simulated_s": round(sim_s, 3), "control_ticks": ticks, "physics_steps": n_steps,
        "physics_hz": cfg.control.physics_hz,
        "simulate_wall_s": round(sim_wall, 4),
        "simulate_rtf": round(sim_s / sim_wall, 1),
        "bare_total_wall_s": round(bare_total, 4),
        "bare_setup_s": round(setup, 4),
        "bare_step_wall_s": round(bare_step, 4),
        "bare_rtf": round(sim_s / bare_step, 1),
        "bare_us_per_physics_step": round(1e6 * bare_step / max(n_steps, 1), 1),
        "bare_rtf_with_setup": round(sim_s / bare_total, 1),
        "ratio_to_bare": round(ratio, 3),
        "simulate_cpu_s": round(median(sim_cpus), 4),
        "bare_cpu_s": round(median([b["cpu_s"] for b in bare]), 4),
        "cpu_ratio_to_bare": round(median(sim_cpus) / median([b["cpu_s"] for b in bare]), 3),
        "loop_ratio_to_bare": round(loop_wall / bare_step, 3),
        "python_us_per_tick": round(1e6 * (loop_wall - bare_step) / max(ticks, 1), 1),
        "inside_own_stepping_s": round(median([x[1] for x in split]), 4),
        "ratio_to_own_stepping": round(median([x[0] / x[1] for x in split]), 3),
        "python_us_per_tick_measured": round(1e6 * (median([x[0] - x[1] for x in split]) - setup) / max(ticks, 1), 1),
        "own_stepping_note": ("the parked car of the bare loop steps faster than the driving, steering car of the "
                              "run; ratio_to_own_stepping divides simulate's wall time by the time its own "
                              "stepSimulation calls took, so only simcar's Python (and set-up) is overhead"),
        "target_ratio_max": RATIO_TARGET, "target_rtf_min": RTF_TARGET,
        "meets_ratio_target": ratio <= RATIO_TARGET,
        "meets_rtf_target": sim_s / sim_wall >= RTF_TARGET,
        "engine_rtf_limit_note": ("bare stepping itself is below the RTF target: the engine does not allow it "
                                  "on this machine" if sim_s / bare_step < RTF_TARGET else
                                  "bare stepping exceeds the RTF target"),
        "previous_default": "physics_hz 240, solver_substeps 1 (the default before docs/convergence.md)",
        "previous_default_wall_s": round(median(old_walls), 4),
        "previous_default_rtf": round(sim_s / median(old_walls), 1),
        "speedup_vs_previous_default": round(median(old_walls) / sim_wall, 2),
        "samples_simulate_wall_s": [round(x, 4) for x in sim_walls],
        "samples_bare_total_wall_s": [round(b["total_s"], 4) for b in bare],
    }
    result["cli"] = bench_drive_cli(quick, sim_s)
    return result


def bench_drive_cli(quick: bool, sim_s: float) -> dict[str, Any]:
    """`simcar drive --track dlc --json` as a user runs it: interpreter start and imports included."""
    reps = REPS["cli"][quick]
    walls = []
    for _ in range(reps):
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "simcar", "drive", "--track", SIM_TRACK, "--json"],
                              cwd=ROOT, capture_output=True, text=True, timeout=300)
        walls.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            return {"error": f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}"}
    wall = median(walls)
    return {"command": f"simcar drive --track {SIM_TRACK} --json", "repetitions": reps,
            "wall_s": round(wall, 3), "rtf_including_start_up": round(sim_s / wall, 1),
            "metrics": json.loads(proc.stdout)}
