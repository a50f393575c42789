"""Where learning pays on top of the delay-aware MPC: a sweep over the steering actuator's
non-linearity (issue "Does learning add anything on top of the strongest controller?").

For each actuator variant (VARIANTS: the default EPS, a softer or less assisted column, more Coulomb
friction, a longer dead time, Autoware's simulator actuator with backlash): collect the training
roads with the baseline tracker, identify the actuator (simcar identify) and tell the MPC; collect
the training roads again with that MPC (its own closed-loop data); train on them (a) the actuator
residual, retrained on its own closed loop (`simcar refine --residual-of`: REFINE_ITERATIONS rounds of
REFINE_RUNS runs per training road with the residual acting) and (b) the paper's compensator (eq. 5 on
the MPC); then on
the evaluation roads, over SEEDS, compare the identified-model MPC, the MPC with the learned
residual at the gain rule's residual gain and the MPC + eq. (5) with the gain rule's kp for it (a gain
of 0: the rule switches it off, the do-no-harm guard). Beside them in every cell, the MPC told RESAMPLES
identifications on resampled runs and told its lag at identification_spread.RESOLUTION_SCALES: what the
reference does for changes no learning made, against which each do-no-harm break is judged. Writes runs/actuator_study/{study.json, study.md, study.png} and the
README's videos/actuator_study.png.
Run: `.venv/bin/python tools/actuator_study.py [--workers 2] [--out DIR] [--runs N] [--ensemble N] [--replot]
[--only PREFIX ...]` (`--only`: the variants whose names start with one of the prefixes; the README's
figure is written only by a run of them all).
"""
import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np
from identification_spread import HARM_BOUNDS, RESOLUTION_SCALES, run_job, verdict   # tools/, beside this file

from simcar.config import SimConfig
from simcar.experiments.collect import DEFAULT_TRACKS, collect
from simcar.experiments.compare import summarise
from simcar.experiments.contenders import ComparisonSpec, reference_configs, run_comparison
from simcar.experiments.tuning import MPC_KP_GRID, choose_gains, residual_gain_scores
from simcar.output.figures import new_figure, save_figure
from simcar.learn.actuator_id import identify, mpc_values, resampled
from simcar.experiments.refine import refine
from simcar.learn.actuator_residual import horizon_of
from simcar.learn.nn.artifact import load_artifact, save_artifact
from simcar.learn.nn.train import train_model
from simcar.logs import find_logs, read_log
from simcar.output.atomic import atomic_write_text
from simcar.metrics import change_percent
from simcar.plant.tracks import load_track
from simcar.runtime.pools import worker_pool

VARIANTS = {
    "default EPS": {},
    "soft column (eps_kp 10)": {"eps_kp_nm_rad": 10.0},
    "integrating column (eps_ki 20)": {"eps_ki_nm_rad_s": 20.0},
    "low assist (0.6)": {"power_assist_ratio": 0.6},
    "sticky column (Coulomb 4 N m)": {"eps_coulomb_friction_nm": 4.0},
    "dead time 0.1 s": {"dead_time_s": 0.1},
    "dead time 0.25 s": {"dead_time_s": 0.25},
    "dead time 0.3 s": {"dead_time_s": 0.3},
    "linear, lag 0.03 s": {"model": "dead_time", "lag_tau_s": 0.03},
    "linear, lag 0.27 s": {"model": "dead_time", "lag_tau_s": 0.27},
    "Autoware's actuator + backlash": {"model": "dead_time", "dead_time_s": 0.25, "lag_tau_s": 0.27,
                                       "backlash_rad": 0.05},
}
"""Actuator variants ([actuator] keys; power_assist_ratio is [vehicle]'s)."""
SEEDS = (0, 1, 2)
TRACKS = ("dlc", "iso_lane_change")
RUNS = ("baseline", "mpc", "mpc_learned_actuator", "mpc_learned")
REFINE_ITERATIONS, REFINE_RUNS = 3, 3
"""`simcar refine --residual-of` on each variant: retraining rounds, closed-loop runs per training road."""
RESAMPLES = 4
"""Identifications on resampled training runs whose MPCs run beside the reference in every cell."""


def variant_config(changes: dict) -> SimConfig:
    cfg = SimConfig()
    vehicle = {k: v for k, v in changes.items() if k == "power_assist_ratio"}
    actuator = {k: v for k, v in changes.items() if k != "power_assist_ratio"}
    if vehicle:
        cfg = cfg.replace("vehicle", **vehicle)
    return cfg.replace("actuator", **actuator) if actuator else cfg


def study_variant(name: str, changes: dict, out: Path, minutes_runs: int, workers: int, ensemble: int) -> dict:
    work = out / name.replace(" ", "_").replace("(", "").replace(")", "").replace("'", "").replace(",", "")
    cfg = variant_config(changes)
    collect(work / "collect_baseline", list(DEFAULT_TRACKS), minutes_runs, cfg, workers=workers, progress=False,
            resume=True, test_runs_per_track=1)
    logs = [read_log(p) for p in find_logs([work / "collect_baseline"])]
    train = [lg for lg in logs if lg.meta.get("split") == "train"]
    ident = identify(train)
    mpc_cfg = cfg.replace("control", tracker="mpc").replace("mpc", **mpc_values(ident))
    collect(work / "collect_mpc", list(DEFAULT_TRACKS), minutes_runs, mpc_cfg, workers=workers, progress=False,
            resume=True, test_runs_per_track=1)
    mlogs = [read_log(p) for p in find_logs([work / "collect_mpc"])]
    h = horizon_of(ident["fit"])
    runs = RUNS if h >= 1 else tuple(r for r in RUNS if r != "mpc_learned_actuator")   # no pipeline: no residual
    residual, residual_gain, per_step, residual_dir = None, None, None, None
    if h >= 1:   # the residual retrained on its own closed loop (simcar refine --residual-of), then the gain rule
        refined = refine([work / "collect_mpc"], work / "refine", REFINE_ITERATIONS, cfg, runs=REFINE_RUNS,
                         ensemble=ensemble, workers=workers, residual_of=ident)
        kept = refined["kept_iteration"]
        residual_dir = work / "refine" / ("model" if kept is not None else "iter_0/model")
        residual = load_artifact(residual_dir)
        residual_gain = ((2.0, 0.0) if kept is None   # no iteration kept every training run within 5 %: off
                         else min(residual_gain_scores(mpc_cfg, residual_dir, "mpc", workers)))   # (score, gain)
        mpc_cfg = mpc_cfg.replace("mpc", actuator_residual_gain=residual_gain[1])
        per_step = residual.metrics["linear_model_rmse_per_step_rad"]
    save_artifact(train_model(mlogs, ensemble=ensemble), work / "tdnn_mpc", force=True)
    gains = choose_gains(work / "tdnn_mpc", mpc_cfg, MPC_KP_GRID, (0.0,), (0.0,), workers)   # the gain rule
    cells = []
    for track in TRACKS:
        for seed in SEEDS:
            results = run_comparison(load_track(track), mpc_cfg.replace("control", tracker="preview")
                                     .replace("run", seed=seed),
                                     ComparisonSpec(str(work / "tdnn_mpc"), runs, check_model=False,
                                                    mpc_model_dir=str(work / "tdnn_mpc"),
                                                    residual_model_dir=str(residual_dir), mpc_gains=gains))
            cells.append({"track": track, "seed": seed, "summary": summarise(results)})
    fits = resampled(train, RESAMPLES, seed=0)
    lag = mpc_cfg.mpc.actuator_lag_tau_s
    told = [mpc_values(f) for f in fits] + [{"actuator_lag_tau_s": lag * sc} for sc in RESOLUTION_SCALES]
    for cell, runs_of_cell in zip(cells, told_runs(mpc_cfg, told, workers)):   # one pool for both
        cell["reidentified"], cell["resolution"] = runs_of_cell[:len(fits)], runs_of_cell[len(fits):]
    return {"name": name, "changes": changes, "identified": ident["fit"], "pure_delay": ident["pure_delay"],
            "reidentified_told": [mpc_values(f) for f in fits], "mpc_compensator_gains": gains,
            "residual_gain": None if residual_gain is None else {"gain": residual_gain[1], "score": residual_gain[0]},
            "residual_refine": None if h < 1 else {"kept_iteration": kept, "scores": [
                r["training_road_score"] for r in refined["iterations"]], "worst_run_percent": [
                r["worst_run_change_percent"] for r in refined["iterations"]]},
            "linear_model_rmse_per_step_rad": per_step,
            "residual_test_rmse_rad": residual.metrics["test"]["all"]["rmse"] if residual else None,
            "residual_test_ce": residual.metrics["test"]["all"]["ce"] if residual else None, "cells": cells}


def told_runs(mpc_cfg: SimConfig, told: list[dict], workers: int) -> list[list[dict]]:
    """Each cell's (TRACKS x SEEDS, in the study's order) metrics of the MPC told each of `told` ([mpc]
    values): the study's MPC row (compare's reference config) with only what it is told changed."""
    mpc = reference_configs(mpc_cfg.replace("control", tracker="preview"))[1]
    configs = [mpc.replace("mpc", **values) for values in told]
    jobs = [(track, seed, "told", cfg) for track in TRACKS for seed in SEEDS for cfg in configs]
    with worker_pool(workers) as pool:
        flat = [{k: m[k] for k in (*HARM_BOUNDS, "status")} for m in pool.map(run_job, jobs, chunksize=1)]
    n = len(told)
    return [flat[i:i + n] for i in range(0, len(flat), n)]


def cell_change(cell: dict, runs: dict, key: str) -> float | None:
    """% change of `runs[key]` (a run's metrics) against the cell's MPC; None where either did not complete."""
    ref = cell["summary"]["mpc"]
    if runs["status"] != "completed" or ref["status"] != "completed":
        return None
    return change_percent(ref[key], runs[key])


def reidentified_range(variant: dict) -> dict:
    """Per metric: the range over resamples of their median change (over cells) against the MPC, and the
    worst cell of any resample; {} where no cell has both runs completed."""
    out = {}
    cells = [c for c in variant["cells"] if c.get("reidentified")]
    if not cells:
        return {}
    for key in HARM_BOUNDS:
        per_fit = [[cell_change(c, c["reidentified"][i], key) for c in cells]
                   for i in range(len(cells[0]["reidentified"]))]
        per_fit = [[x for x in xs if x is not None] for xs in per_fit]
        per_fit = [xs for xs in per_fit if xs]
        if not per_fit:   # the MPC did not complete a run there
            return {}
        medians = [float(np.median(xs)) for xs in per_fit]
        out[key] = {"low": min(medians), "high": max(medians), "worst": max(max(xs) for xs in per_fit)}
    return out


def harm_cells(study: dict) -> list[dict]:
    """Every cell where a learned variant breaks a do-no-harm bound, with the re-identified MPCs' changes
    in the same cell, the changes of the MPC told its lag at RESOLUTION_SCALES there and the verdict
    (identification_spread.verdict: "beyond" that resolution or "unresolved")."""
    out = []
    for v in study["variants"]:
        for c in v["cells"]:
            for run in ("mpc_learned_actuator", "mpc_learned"):
                if run not in c["summary"]:
                    continue
                for key, bound in HARM_BOUNDS.items():
                    ch = cell_change(c, c["summary"][run], key)
                    if ch is None or ch <= bound:
                        continue
                    re_id, res = ([x for x in (cell_change(c, r, key) for r in c.get(told, [])) if x is not None]
                                  for told in ("reidentified", "resolution"))
                    out.append({"variant": v["name"], "run": run, "track": c["track"], "seed": c["seed"],
                                "metric": key, "change": ch, "reidentified": re_id, "resolution": res,
                                "verdict": verdict(ch, bound, res) if res else "unresolved"})
    return out


def gains(variant: dict, run: str) -> dict:
    """Median (over tracks and seeds) change of `run` against the identified-model MPC, in %, and its worst cell."""
    out = {}
    for key in HARM_BOUNDS:
        ch = [x for x in (cell_change(c, c["summary"][run], key) for c in variant["cells"] if run in c["summary"])
              if x is not None]
        out[key] = {"median": float(np.median(ch)) if ch else None, "worst": float(np.max(ch)) if ch else None}
    return out


def per_road_lines(study: dict) -> list[str]:
    """Markdown lines: each learned variant the rule left on, per road, its median change over seeds
    against the MPC and its worst seed, max error / oscillation."""
    lines = ["| actuator, learned variant | " + " | ".join(f"{t}: max error / oscillation" for t in study["tracks"]) + " |",
             "|---|" + "---|" * len(study["tracks"])]
    for v in study["variants"]:
        for run, label, on in (("mpc_learned_actuator", "residual", (v.get("residual_gain") or {}).get("gain")),
                               ("mpc_learned", "eq. (5) on the MPC", v["mpc_compensator_gains"]["kp"])):
            if not on:
                continue
            cols = []
            for track in study["tracks"]:
                cells = [c for c in v["cells"] if c["track"] == track and run in c["summary"]]
                parts = []
                for key in HARM_BOUNDS:
                    ch = [x for x in (cell_change(c, c["summary"][run], key) for c in cells) if x is not None]
                    parts.append(f"{np.median(ch):+.1f} % (worst {max(ch):+.1f})" if ch else "n/a")
                cols.append(" / ".join(parts))
            lines.append(f"| {v['name']}, {label} ({'gain' if run == 'mpc_learned_actuator' else 'kp'} {on:g}) | "
                         + " | ".join(cols) + " |")
    return lines


def markdown(study: dict) -> str:
    lines = ["| actuator | identified (dead time, lag, gain) | fit RMSE (rad) | h-step RMSE: linear / learned (rad) "
             "| MPC max error (m) | residual gain (rule; refine's kept iteration) | learned residual: max error / oscillation vs MPC "
             "| eq. (5) kp (rule) | MPC + eq. (5): max error / oscillation vs MPC "
             "| MPC re-identified: max error / oscillation vs MPC |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for v in study["variants"]:
        f = v["identified"]
        mpc_err = np.median([c["summary"]["mpc"]["max_abs_lateral_error"] for c in v["cells"]])
        cols = []
        for run in ("mpc_learned_actuator", "mpc_learned"):
            g = gains(v, run)
            cols.append(" / ".join(f"{g[k]['median']:+.1f} % (worst {g[k]['worst']:+.1f})" if g[k]["median"] is not None
                                   else "n/a" for k in ("max_abs_lateral_error", "steering_oscillation")))
        steps = (f"{v['linear_model_rmse_per_step_rad'][-1]:.4f} / {v['residual_test_rmse_rad']:.4f}"
                 if v.get("linear_model_rmse_per_step_rad") else "n/a (no whole tick of dead time)")
        rgain = f"{v['residual_gain']['gain']:g}" if v.get("residual_gain") else "n/a"
        if v.get("residual_refine"):
            kept = v["residual_refine"]["kept_iteration"]
            rgain += f" (refine kept {'none' if kept is None else 'iteration %d' % kept})"
        band = reidentified_range(v)
        cols.append(" / ".join(f"{band[k]['low']:+.1f} to {band[k]['high']:+.1f} % (worst {band[k]['worst']:+.1f})"
                               for k in HARM_BOUNDS) if band else "n/a")
        lines.append(f"| {v['name']} | {f['dead_time_s']:.3f} s, {f['lag_tau_s']:.3f} s, {f['gain']:.3f} | "
                     f"{f['rmse_rad']:.4f} | {steps} | {mpc_err:.3f} | {rgain} | {cols[0]} | "
                     f"{v['mpc_compensator_gains']['kp']:g} | {cols[1]} | {cols[2]} |")
    lines += ["", "Per road, where the rule left a learned variant on (median of the seeds, worst seed, against the "
              "identified-model MPC):", "", *per_road_lines(study)]
    harm = harm_cells(study)
    scales = " / ".join(f"x{sc:g}" for sc in RESOLUTION_SCALES)
    lines += ["", f"Cells where a learned variant breaks a do-no-harm bound (max error +{HARM_BOUNDS['max_abs_lateral_error']:g} %, "
              f"oscillation +{HARM_BOUNDS['steering_oscillation']:g} %): {len(harm)}, "
              f"{sum(h['verdict'] == 'beyond' for h in harm)} beyond the cell's resolution (every change of the MPC "
              f"told its lag {scales} in the cell is smaller)"]
    if harm:
        lines += ["", "| actuator | variant | road, seed | metric | change vs MPC | re-identified MPCs' changes in the cell "
                  f"| the MPC told its lag {scales} | verdict |",
                  "|---|---|---|---|---|---|---|---|"]
        names = {"mpc_learned_actuator": "residual", "mpc_learned": "eq. (5)",
                 "max_abs_lateral_error": "max error", "steering_oscillation": "oscillation"}
        for h in harm:
            re_id, res = (", ".join(f"{x:+.1f} %" for x in h[told]) or "n/a" for told in ("reidentified", "resolution"))
            lines.append(f"| {h['variant']} | {names[h['run']]} | {h['track']}, {h['seed']} | {names[h['metric']]} | "
                         f"{h['change']:+.1f} % | {re_id} | {res} | {h['verdict']} |")
    return "\n".join(lines) + "\n"


def plot(study: dict, path: Path) -> None:
    fig = new_figure(7, 4.5)
    ax = fig.subplots()
    for run, marker, label in (("mpc_learned_actuator", "o", "MPC with learned actuator residual"),
                               ("mpc_learned", "s", "MPC + learned compensator (eq. 5)")):
        xs = [v["identified"]["rmse_rad"] for v in study["variants"]]
        ys = [gains(v, run)["max_abs_lateral_error"]["median"] for v in study["variants"]]
        ax.scatter(xs, ys, marker=marker, label=label)
        for x, y, v in zip(xs, ys, study["variants"]):
            if y is not None and abs(y) >= 1.0:   # the variants where learning changed something
                ax.annotate(v["name"], (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    for v in study["variants"]:   # how far the MPC itself moves when identified again on resampled runs
        band = reidentified_range(v).get("max_abs_lateral_error")
        if band:
            ax.vlines(v["identified"]["rmse_rad"], band["low"], band["high"], color="0.6", lw=3, alpha=0.6, zorder=0,
                      label="MPC re-identified on resampled runs (range of medians)"
                      if v is study["variants"][0] else None)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=50)
    ends = [y for line in ax.collections for seg in getattr(line, "get_segments", lambda: [])() for _, y in seg]
    if ends:   # vlines do not widen a symlog axis by themselves
        low, high = min(ends + [ax.get_ylim()[0]]), max(ends + [ax.get_ylim()[1]])
        ax.set_ylim(low - 0.1 * abs(low), high + 0.2 * abs(high))
    ax.legend(fontsize=8, loc="lower center")
    ax.set(xlabel="identified actuator model's RMSE (rad, log scale; unlabelled points: within 1 % of the MPC)", ylabel="max |lateral error| vs identified-model MPC (%)",
           title="Learning on top of the delay-aware MPC (medians over roads, seeds)")
    ax.grid(alpha=0.3)
    save_figure(fig, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/actuator_study")
    parser.add_argument("--runs", type=int, default=5, help="collection runs per training road and variant")
    parser.add_argument("--ensemble", type=int, default=5)
    parser.add_argument("--replot", action="store_true", help="redraw study.md and study.png from study.json")
    parser.add_argument("--only", nargs="+", metavar="PREFIX", default=None,
                        help="study only the variants whose names start with one of these (e.g. 'soft' 'low')")
    args = parser.parse_args()
    chosen = {name: changes for name, changes in VARIANTS.items()
              if args.only is None or any(name.startswith(prefix) for prefix in args.only)}
    if not chosen:
        parser.error(f"--only {' '.join(args.only)} names no variant; the variants: {'; '.join(VARIANTS)}")
    out = Path(args.out)
    if args.replot:
        study = json.loads((out / "study.json").read_text())
        atomic_write_text(out / "study.md", markdown(study))
        plot(study, out / "study.png")
        shutil.copy(out / "study.png", Path(__file__).resolve().parents[1] / "videos" / "actuator_study.png")
        print(f"wrote {out}/study.md, study.png")
        return
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    variants = []
    for name, changes in chosen.items():
        variants.append(study_variant(name, changes, out, args.runs, args.workers, args.ensemble))
        print(f"{name}: done at {time.perf_counter() - t0:.0f} s", flush=True)
    study = {"variants": variants, "seeds": list(SEEDS), "tracks": list(TRACKS), "runs_per_road": args.runs,
             "ensemble": args.ensemble, "seconds": round(time.perf_counter() - t0, 1)}
    atomic_write_text(out / "study.json", json.dumps(study, indent=1) + "\n")
    atomic_write_text(out / "study.md", markdown(study))
    plot(study, out / "study.png")
    if len(chosen) == len(VARIANTS):
        shutil.copy(out / "study.png", Path(__file__).resolve().parents[1] / "videos" / "actuator_study.png")   # README
    print(markdown(study))
    print(f"wrote {out}/study.json, study.md, study.png in {study['seconds']} s")


if __name__ == "__main__":
    main()
