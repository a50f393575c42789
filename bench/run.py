"""`make bench`: every speed figure of the project, printed as a table and written to
bench/results.json (atomically).

Sections (each figure the median of several repetitions):

1. simulation: `simulate()` on the DLC (what `simcar drive --track dlc` runs) against bare
   `stepSimulation` on the same world, car, time step and number of physics steps, pinned to one
   core: real-time factors and their ratio (issue 2 targets: within 25 % of bare, >= 200x real time);
2. collect: throughput of `collect` with 1 and 2 workers on the same small plan (target ratio >= 1.8);
3. training: vectorised vs looped ensemble training (bench/train_bench.py);
4. predictor: per-tick latency NumPy vs torch (bench/predictor_bench.py);
5. rendering: EGL and TinyRenderer frames per second (bench/render_bench.py);
6. demo: wall time per stage, from runs/demo/timings.json.

A section whose helper is missing or fails is recorded with a note and the rest still runs.

    python bench/run.py            # full repetitions
    python bench/run.py --quick    # fewer repetitions, no full DLC comparison video
    python bench/run.py --only simulation collect   # re-measure these, keep the rest of the file
"""
from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import importlib
import importlib.metadata
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parent.parent
BENCH_DIR = ROOT / "bench"
RESULTS = BENCH_DIR / "results.json"
DEMO_TIMINGS = ROOT / "runs" / "demo" / "timings.json"
SECTIONS = ("simulation", "collect", "training", "predictor", "rendering", "sweep", "demo")

SIM_TRACK = "dlc"
RATIO_TARGET = 1.25
RTF_TARGET = 200.0
COLLECT_TRACKS = ("rfs_straight", "rfs_uturn", "rfs_slope")
COLLECT_RUNS_PER_TRACK = 4   # the default collection (simcar.experiments.collect.DEFAULT_RUNS_PER_TRACK): 12 runs
COLLECT_RATIO_TARGET = 1.8

# repetitions per section: (full, --quick)
REPS = {"simulation": (5, 3), "cli": (3, 1), "collect": (3, 1), "training": (3, 1), "predictor": (5, 2),
        "rendering": (3, 1)}

if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
if str(BENCH_DIR) not in sys.path:
    sys.path.insert(0, str(BENCH_DIR))


# ------------------------------------------------------------------ helpers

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


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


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
        "cpu_model": _cpu_model(),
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


# ------------------------------------------------------------------ 1. simulation

def _bare_stepping(track, cfg, n_steps: int) -> dict[str, float]:
    """The same world, car and time step as simulate(), stepped n_steps times with nothing in between."""
    import pybullet as p

    from simcar.sim import open_world

    c0 = time.process_time()
    t0 = time.perf_counter()
    client, _ = open_world(track, cfg, track.speed_at(0.0))
    try:
        t1 = time.perf_counter()
        step = p.stepSimulation
        for _ in range(n_steps):
            step(physicsClientId=client)
        t2 = time.perf_counter()
    finally:
        p.disconnect(client)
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


# ------------------------------------------------------------------ 2. collect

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


# ------------------------------------------------------------------ 3.-5. helpers by other engineers

def bench_training(quick: bool) -> dict[str, Any]:
    mod, why = _optional("train_bench")
    if mod is None:
        return {"skipped": why}
    reps = REPS["training"][quick]
    samples = [mod.measure_training() for _ in range(reps)]
    out = median_dicts(samples)
    if "vectorised_s" in out and "loop_s" in out and out["vectorised_s"]:
        out["loop_over_vectorised"] = round(out["loop_s"] / out["vectorised_s"], 2)
    out["repetitions"] = reps
    return out


def bench_predictor(quick: bool) -> dict[str, Any]:
    mod, why = _optional("predictor_bench")
    if mod is None:
        return {"skipped": why}
    reps = REPS["predictor"][quick]
    samples = [mod.measure_latency() for _ in range(reps)]
    out = median_dicts(samples)
    if out.get("numpy_median_us"):
        out["torch_over_numpy"] = round(out["torch_median_us"] / out["numpy_median_us"], 2)
    out["repetitions"] = reps
    return out


def bench_rendering(quick: bool) -> dict[str, Any]:
    mod, why = _optional("render_bench")
    if mod is None:
        return {"skipped": why}
    reps = REPS["rendering"][quick]
    if quick and all(hasattr(mod, n) for n in ("_dlc_logs", "_head", "renderer_fps")):
        # frames per second only; the full 24 s two-panel comparison video is left to the full bench
        from simcar.render.replay_scene import egl_status
        with tempfile.TemporaryDirectory(prefix="simcar-bench-render-") as tmp:
            folder = Path(tmp)
            baseline, _ = mod._dlc_logs(folder)
            short = mod._head(baseline, 3.0, folder / "short.parquet")
            egl_ok, egl_why = egl_status()
            samples = [{"egl": egl_ok or egl_why,
                        "egl_fps_1280x720": mod.renderer_fps("egl", short, folder / "egl.mp4") if egl_ok else None,
                        "tiny_fps_1280x720": mod.renderer_fps("tiny", short, folder / "tiny.mp4")}
                       for _ in range(reps)]
        out = median_dicts(samples)
        out["dlc_compare"] = "skipped in --quick (run bench/run.py without --quick)"
    else:
        run = getattr(mod, "run", None) or getattr(mod, "measure_rendering", None)
        if run is None:
            return {"skipped": "bench/render_bench.py has no run() function"}
        out = median_dicts([run() for _ in range(reps)])
    egl, tiny = out.get("egl_fps_1280x720"), out.get("tiny_fps_1280x720")
    if isinstance(egl, (int, float)) and isinstance(tiny, (int, float)) and tiny:
        out["egl_over_tiny"] = round(egl / tiny, 2)
    out["repetitions"] = reps
    return out


# ------------------------------------------------------------------ 6. demo

def bench_demo(quick: bool) -> dict[str, Any]:
    if not DEMO_TIMINGS.exists():
        return {"skipped": f"{DEMO_TIMINGS.relative_to(ROOT)} is missing; run `make demo` first"}
    data = json.loads(DEMO_TIMINGS.read_text())
    stages = data.get("stages_s", data)
    return {"source": str(DEMO_TIMINGS.relative_to(ROOT)), "fast": data.get("fast"),
            "stages_s": stages, "total_s": data.get("total_s", round(sum(stages.values()), 1)),
            "timings_mtime": _dt.datetime.fromtimestamp(DEMO_TIMINGS.stat().st_mtime, _dt.timezone.utc)
            .isoformat(timespec="seconds")}


BENCHES: dict[str, Callable[[bool], dict[str, Any]]] = {
    "simulation": bench_simulation, "collect": bench_collect, "training": bench_training,
    "predictor": bench_predictor, "rendering": bench_rendering, "demo": bench_demo,
    "sweep": lambda quick: _optional("sweep_bench")[0].measure_sweep(),   # bench/sweep_bench.py
}


# ------------------------------------------------------------------ table

def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return f"{v:.4g}{unit}"
    return f"{v}{unit}"


def table(results: dict[str, Any]) -> str:
    rows: list[tuple[str, str, str]] = []
    s = results.get("simulation", {})
    if "simulate_rtf" in s:
        rows += [("simulation", f"simulate({s['track']}) real-time factor, 1 core", _fmt(s["simulate_rtf"], "x")),
                 ("", "bare stepSimulation real-time factor (steps only)", _fmt(s["bare_rtf"], "x")),
                 ("", "bare, with connect/world/car set-up", _fmt(s["bare_rtf_with_setup"], "x")),
                 ("", f"simulate / bare wall time (target <= {RATIO_TARGET})",
                  f"{_fmt(s['ratio_to_bare'])} ({_fmt(s['meets_ratio_target'])})"),
                 ("", "control loop / bare stepping (set-up excluded)", _fmt(s["loop_ratio_to_bare"])),
                 ("", "simulate / bare CPU time (less sensitive to load)", _fmt(s["cpu_ratio_to_bare"])),
                 ("", f"RTF >= {RTF_TARGET:.0f}x", _fmt(s["meets_rtf_target"])),
                 ("", "Python per control tick", _fmt(s["python_us_per_tick"], " us")),
                 ("", "simulate / its own stepSimulation calls", _fmt(s["ratio_to_own_stepping"])),
                 ("", "Python per control tick, measured outside stepping", _fmt(s["python_us_per_tick_measured"], " us"))]
        cli = s.get("cli", {})
        if "wall_s" in cli:
            rows.append(("", "`simcar drive --track dlc` wall (process start incl.)", _fmt(cli["wall_s"], " s")))
    c = results.get("collect", {})
    if "throughput_ratio" in c:
        rows += [("collect", "--workers 1", f"{_fmt(c['workers_1']['samples_per_s'])} samples/s, "
                                            f"{_fmt(c['workers_1']['runs_per_s'])} runs/s"),
                 ("", "--workers 2", f"{_fmt(c['workers_2']['samples_per_s'])} samples/s, "
                                     f"{_fmt(c['workers_2']['runs_per_s'])} runs/s"),
                 ("", f"ratio (target >= {COLLECT_RATIO_TARGET})",
                  f"{_fmt(c['throughput_ratio'])} ({_fmt(c['meets_target'])})")]
    t = results.get("training", {})
    if "vectorised_s" in t:
        rows += [("training", f"{t.get('members')}-member ensemble, {t.get('fixed_epochs')} epochs, vectorised",
                  _fmt(t["vectorised_s"], " s")),
                 ("", "looped over members", _fmt(t["loop_s"], " s")),
                 ("", "loop / vectorised", _fmt(t.get("loop_over_vectorised"), "x"))]
    pr = results.get("predictor", {})
    if "numpy_median_us" in pr:
        rows += [("predictor", "NumPy per tick (median)", _fmt(pr["numpy_median_us"], " us")),
                 ("", "torch per tick (median)", _fmt(pr["torch_median_us"], " us")),
                 ("", "torch / NumPy", _fmt(pr.get("torch_over_numpy"), "x"))]
    r = results.get("rendering", {})
    if "tiny_fps_1280x720" in r:
        rows += [("rendering", "EGL fps, 1280x720", _fmt(r.get("egl_fps_1280x720"))),
                 ("", "TinyRenderer fps, 1280x720", _fmt(r.get("tiny_fps_1280x720")))]
        if "dlc_compare_seconds" in r:
            rows.append(("", "DLC comparison video (2 panels, 24 s)", _fmt(r["dlc_compare_seconds"], " s")))
    sw = results.get("sweep", {})
    rows += [("sweep" if i == 0 else "", k, _fmt(v)) for i, (k, v) in enumerate(
        (k, v) for k, v in sw.items() if k.endswith(("_s", "_per_s")) or k.startswith("ray_over"))]
    d = results.get("demo", {})
    if "stages_s" in d:
        for i, (stage, sec) in enumerate(d["stages_s"].items()):
            rows.append(("demo" if i == 0 else "", stage, _fmt(float(sec), " s")))
        rows.append(("", "total" + (" (--fast)" if d.get("fast") else ""), _fmt(float(d["total_s"]), " s")))
    for name in SECTIONS:
        sec = results.get(name, {})
        if "skipped" in sec or "error" in sec:
            rows.append((name, "skipped" if "skipped" in sec else "ERROR", sec.get("skipped") or sec.get("error")))
    w = [max(len(r[i]) for r in rows) for i in range(2)] if rows else [0, 0]
    return "\n".join(f"{a:<{w[0]}}  {b:<{w[1]}}  {c}" for a, b, c in rows)


# ------------------------------------------------------------------ main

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
