"""`simcar sweep`: the comparison over dead time x speed x seed x track.

The method is data-driven, so each dead time gets its own data and model:
collect the RFS set with that actuator, train the default TDNN ensemble on it
(horizon from the delay analysis of that data), then run the four-way
comparison in every cell, with kp chosen for that actuator by the gain rule of
`simcar/experiments/tuning.py` (on the RFS tracks). Cells run in parallel processes. Writes
`sweep.json`, `sweep.md` and `sweep_heatmap.png` into DIR.
"""
from __future__ import annotations

import json
import math
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from simcar import __version__
from simcar.experiments.collect import DEFAULT_MINUTES, DEFAULT_TRACKS, collect, runs_for_minutes
from simcar.experiments.compare import METRIC_KEYS, json_clean, run_comparison, summarise
from simcar.config import SimConfig, load_config
from simcar.errors import SimcarError
from simcar.logs import atomic_write_text, find_logs, read_log
from simcar.figures import new_figure, save_figure
from simcar.plant.tracks import load_track
from simcar.experiments.tuning import choose_gains

UNSTABLE_STATUSES = ("off_road", "rolled_over", "stalled", "timeout")
SWEEP_KP = (0.25, 0.5, 0.75)
"""The kp grid the gain rule searches for each dead time."""


def train_for_dead_time(cfg: SimConfig, work: Path, progress: bool) -> tuple[Path, dict[str, float]]:
    """Collect the RFS set with this actuator, train the default model on it and choose kp
    for it by the gain rule (simcar/experiments/tuning.py); returns the model folder and the gains.

    A finished collection and model in `work` are reused only when they were made with the
    same config, tracks and simcar version (stamp.json)."""
    from simcar.learn.nn.artifact import save_artifact
    from simcar.learn.nn.train import train_model

    stamp = json.dumps({"config": cfg.to_dict(), "tracks": {t: load_track(t).fingerprint for t in DEFAULT_TRACKS},
                        "simcar": __version__}, sort_keys=True)
    if work.exists() and (not (work / "stamp.json").exists() or (work / "stamp.json").read_text() != stamp):
        shutil.rmtree(work)   # data or model of another config: never reuse
    work.mkdir(parents=True, exist_ok=True)
    atomic_write_text(work / "stamp.json", stamp)
    data = work / "collect"
    runs = runs_for_minutes(list(DEFAULT_TRACKS), DEFAULT_MINUTES, cfg.control.control_period_s)
    collect(data, list(DEFAULT_TRACKS), runs, cfg, workers=1, resume=True, progress=False)
    model = work / "model"
    if not (model / "model.json").exists():
        logs = [read_log(p) for p in find_logs([data])]
        save_artifact(train_model(logs, progress=progress), model, force=True)
    gains_path = work / "gains.json"
    if not gains_path.exists():
        # the gain rule again for this actuator, over kp (ki, kd as frozen in the config)
        gains = choose_gains(model, cfg, SWEEP_KP, (cfg.compensator.ki,), (cfg.compensator.kd,))
        atomic_write_text(gains_path, json.dumps(gains))
    return model, json.loads(gains_path.read_text())


def speed_args(track_name: str, speed_kmh: float) -> tuple[float | None, float]:
    """(speed override m/s, speed scale): constant speed on constant-speed tracks; on tracks
    with curves slower than their straights, the profile is scaled so its top speed is speed_kmh."""
    track = load_track(track_name)
    top = float(np.max(track.speed_m_s))
    if np.ptp(track.speed_m_s) < 1e-6:
        return speed_kmh / 3.6, 1.0
    return None, speed_kmh / 3.6 / top


def run_cell(cell: dict[str, Any], cfg: SimConfig) -> dict[str, Any]:
    """One cell: the four-way comparison; returns the cell with its compare summary."""
    track = load_track(cell["track"])
    run_cfg = (cfg.replace("actuator", dead_time_s=cell["dead_time_s"]).replace("run", seed=cell["seed"])
               .replace("compensator", kp=cell["gains"]["kp"], ki=cell["gains"]["ki"], kd=cell["gains"]["kd"]))
    override, scale = speed_args(cell["track"], cell["speed_kmh"])
    results = run_comparison(track, run_cfg, cell["model"], override, scale)
    return dict(cell, summary=summarise(results))


def aggregate(cells: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and worst case over the cells of the learned and known-delay compensators."""
    out: dict[str, Any] = {"cells": len(cells)}
    for name in ("learned", "known_delay"):
        agg: dict[str, Any] = {}
        for key in METRIC_KEYS:
            ch = np.array([c["summary"][name]["change_percent"][key] for c in cells], float)
            agg[f"{key}_change_percent"] = {"median": float(np.nanmedian(ch)), "worst": float(np.nanmax(ch))}
        gc = np.array([c["summary"][name].get("gap_closure", {}).get("max_abs_lateral_error", math.nan)
                       for c in cells], float)
        agg["gap_closure_max_error"] = {"median": float(np.nanmedian(gc)), "worst": float(np.nanmin(gc))}
        agg["unstable_runs"] = sum(c["summary"][name]["status"] in UNSTABLE_STATUSES for c in cells)
        agg["cells_more_than_5pct_worse_max_error"] = int(np.sum(
            np.array([c["summary"][name]["change_percent"]["max_abs_lateral_error"] for c in cells]) > 5.0))
        out[name] = agg
    out["baseline_unstable_runs"] = sum(c["summary"]["baseline"]["status"] in UNSTABLE_STATUSES for c in cells)
    out["no_delay_unstable_runs"] = sum(c["summary"]["no_delay"]["status"] in UNSTABLE_STATUSES for c in cells)
    return out


def markdown(result: dict[str, Any]) -> str:
    agg = result["aggregate"]
    lines = ["## Sweep", "",
             f"{agg['cells']} cells: dead time {result['dead_times_s']} s x speed {result['speeds_kmh']} km/h x "
             f"{result['seeds']} seeds x tracks {', '.join(result['tracks'])}; one model trained per dead time.", "",
             "| compensator | max error change (median / worst) | oscillation change (median / worst) | "
             "gap closure, max error (median / worst) | unstable runs | cells > 5 % worse |",
             "|---|---|---|---|---|---|"]
    for name in ("learned", "known_delay"):
        a = agg[name]
        me, osc, gc = a["max_abs_lateral_error_change_percent"], a["steering_oscillation_change_percent"], \
            a["gap_closure_max_error"]
        lines.append(f"| {name} | {me['median']:+.1f} % / {me['worst']:+.1f} % | {osc['median']:+.1f} % / "
                     f"{osc['worst']:+.1f} % | {100 * gc['median']:.0f} % / {100 * gc['worst']:.0f} % | "
                     f"{a['unstable_runs']} | {a['cells_more_than_5pct_worse_max_error']} |")
    kp = {c["dead_time_s"]: c["gains"]["kp"] for c in result["cells"]}
    lines += ["", "kp chosen per dead time on the RFS tracks: "
              + ", ".join(f"{d:g} s: {k:g}" for d, k in sorted(kp.items())) + "."]
    lines += ["", f"Baseline runs off the road or otherwise unstable: {agg['baseline_unstable_runs']}; "
              f"no-delay runs: {agg['no_delay_unstable_runs']}.", "",
              "Per cell (median over seeds), learned compensator, change of max |lateral error| vs baseline:", ""]
    for track in result["tracks"]:
        lines += [f"**{track}**", "", "| dead time (s) | " + " | ".join(f"{v:g} km/h" for v in result["speeds_kmh"]) + " |",
                  "|---" * (len(result["speeds_kmh"]) + 1) + "|"]
        grid = _grid(result["cells"], track, result["dead_times_s"], result["speeds_kmh"])
        for d, row in zip(result["dead_times_s"], grid):
            lines.append(f"| {d:g} | " + " | ".join(f"{v:+.1f} %" for v in row) + " |")
        lines.append("")
    return "\n".join(lines)


def _grid(cells, track, dead_times, speeds) -> np.ndarray:
    grid = np.full((len(dead_times), len(speeds)), np.nan)
    for i, d in enumerate(dead_times):
        for j, v in enumerate(speeds):
            vals = [c["summary"]["learned"]["change_percent"]["max_abs_lateral_error"] for c in cells
                    if c["track"] == track and c["dead_time_s"] == d and c["speed_kmh"] == v]
            if vals:
                grid[i, j] = float(np.median(vals))
    return grid


def plot_heatmap(result: dict[str, Any], path: Path) -> Path:
    tracks = result["tracks"]
    fig = new_figure(4.2 * len(tracks), 3.8)
    axes = np.atleast_1d(fig.subplots(1, len(tracks)))
    for ax, track in zip(axes, tracks):
        grid = _grid(result["cells"], track, result["dead_times_s"], result["speeds_kmh"])
        im = ax.imshow(grid, cmap="RdYlGn_r", vmin=-100, vmax=100, aspect="auto", origin="lower")
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                ax.text(j, i, f"{grid[i, j]:+.0f}%", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(result["speeds_kmh"])), [f"{v:g}" for v in result["speeds_kmh"]])
        ax.set_yticks(range(len(result["dead_times_s"])), [f"{d:g}" for d in result["dead_times_s"]])
        ax.set(xlabel="speed (km/h)", ylabel="dead time (s)", title=f"{track}: max error change, learned")
    fig.colorbar(im, ax=list(axes), label="% vs delayed baseline")
    return save_figure(fig, path)


def sweep(out_dir: str | Path, dead_times: list[float], speeds: list[float], seeds: int, tracks: list[str],
          cfg: SimConfig, workers: int = 2, progress: bool = True) -> dict[str, Any]:
    """Run the whole sweep; returns the result written to sweep.json."""
    if seeds < 1:
        raise SimcarError(f"--seeds {seeds} must be at least 1")
    if workers < 1:
        raise SimcarError(f"--workers {workers} must be at least 1")
    for d in dead_times:
        if not math.isfinite(d) or d < 0 or d > 1.0:
            raise SimcarError(f"dead time {d} s is impossible; give values between 0 and 1 s")
    for v in speeds:
        if not math.isfinite(v) or v <= 0 or v > 150:
            raise SimcarError(f"speed {v} km/h is impossible; give values between 1 and 150 km/h")
    for t in tracks:
        load_track(t)
    out = Path(out_dir)
    models, gains = {}, {}
    for d in tqdm(dead_times, desc="collect+train+gains", unit="dead time", disable=not progress, file=sys.stderr):
        models[d], gains[d] = train_for_dead_time(cfg.replace("actuator", dead_time_s=d), out / f"dead_time_{d:g}",
                                                  False)
    cells = [{"track": t, "dead_time_s": d, "speed_kmh": v, "seed": cfg.run.seed + k, "model": str(models[d]),
              "gains": gains[d]}
             for t in tracks for d in dead_times for v in speeds for k in range(seeds)]
    done: list[dict[str, Any]] = []
    bar = tqdm(total=len(cells), desc="sweep", unit="cell", disable=not progress, file=sys.stderr)
    try:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(run_cell, c, cfg) for c in cells]
            for fut in as_completed(futures):
                done.append(fut.result())
                bar.update()
    finally:
        bar.close()
        if len(done) < len(cells):
            _write(out, done, dead_times, speeds, seeds, tracks, partial=True)
    return _write(out, done, dead_times, speeds, seeds, tracks, partial=False)


def _write(out: Path, cells, dead_times, speeds, seeds, tracks, partial: bool) -> dict[str, Any]:
    order = {(t, d, v): i for i, (t, d, v) in enumerate((t, d, v) for t in tracks for d in dead_times for v in speeds)}
    cells = sorted(cells, key=lambda c: (order[(c["track"], c["dead_time_s"], c["speed_kmh"])], c["seed"]))
    result = {"dead_times_s": list(dead_times), "speeds_kmh": list(speeds), "seeds": seeds, "tracks": list(tracks),
              "partial": partial, "cells": cells, "aggregate": aggregate(cells) if cells else {}}
    atomic_write_text(out / "sweep.json", json.dumps(json_clean(result), indent=1))
    if not partial:
        atomic_write_text(out / "sweep.md", markdown(result))
        plot_heatmap(result, out / "sweep_heatmap.png")
    return result


def main(args) -> int:
    cfg = load_config(args.config)
    try:
        result = sweep(args.out, args.dead_times, args.speeds, args.seeds, args.tracks, cfg, args.workers)
    except KeyboardInterrupt:
        kept = ("finished cells kept in sweep.json (partial: true); "
                if (Path(args.out) / "sweep.json").exists() else "")
        print(f"simcar sweep: interrupted; {kept}complete collections and models kept under {args.out}; "
              "rerun to reuse them", file=sys.stderr)
        return 130
    print(markdown(result))
    print(f"wrote {args.out}/sweep.json, sweep.md, sweep_heatmap.png", file=sys.stderr)
    return 0
