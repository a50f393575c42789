"""How far the identified-model MPC itself moves when its actuator is identified again on resampled
runs, beside what the learned actuator residual changes (issue "Does learning add anything on top of
the strongest controller?").

The collection's training runs are resampled (whole runs, with replacement, `simcar identify
--resamples`: simcar.learn.actuator_id.resampled), each resample identified and the MPC told it; on
each evaluation road and seed, the change of each re-identified MPC and of the MPC with the committed
residual (`simcar compare`'s mpc_learned_actuator row, the gain rule's gain) is taken against the MPC
told the committed identification (`simcar compare`'s mpc row). A change the re-identified MPCs also
show is one a learned variant cannot be told apart from by these runs. Beside them, the MPC told the
committed fit with its lag scaled by LAG_SCALES: what a small change in what it is told does (whether
the tracker rule would find such a lag, and what learning adds on top: tools/tuned_lag_reference.py),
and by RESOLUTION_SCALES: how far a road and seed's figures move for a change that no identification
tells apart, the resolution against which a learned variant's do-no-harm breaks are judged (`verdict`).
Writes OUT/spread.json and OUT/spread.md (default runs/identification_spread).
Run: `.venv/bin/python tools/identification_spread.py [--logs runs/demo/collect] [--resamples 5]
[--seeds 0-4] [--tracks dlc ...] [--workers 2] [--out DIR]` (the logs: the default collection, which
`make demo` writes; the [mpc] defaults were identified from it).
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from simcar.config import SimConfig
from simcar.experiments.contenders import ComparisonSpec, reference_configs, run_config
from simcar.experiments.identify import training_logs
from simcar.experiments.roads import MAX_ERROR_BOUND_PERCENT, OSCILLATION_BOUND_PERCENT
from simcar.experiments.run_options import parse_seeds
from simcar.learn.actuator_id import mpc_values, resampled
from simcar.output.atomic import atomic_write_text
from simcar.metrics import change_percent
from simcar.plant.tracks import builtin_names_by_role, load_track
from simcar.runtime.pools import check_workers, worker_pool
from simcar.resources import residual_model_dir
from simcar.sim import simulate

METRICS = ("max_abs_lateral_error", "steering_oscillation")
LAG_SCALES = (0.93, 1.07)
"""The told lag's scales beside the resamples (0.07: about the lag's spread over resamples of one dead time)."""
RESOLUTION_SCALES = (0.999, 1.001, 0.99, 1.01)
"""Told-lag scales far inside the identification's spread (its lag's std over resamples: 16 %): how much a
cell's figures move for nothing. A learned variant's change within their range is one these runs cannot
call harm."""
HARM_BOUNDS = {"max_abs_lateral_error": MAX_ERROR_BOUND_PERCENT, "steering_oscillation": OSCILLATION_BOUND_PERCENT}
"""Do no harm (`simcar roads`' bounds): a learned variant at most this much worse than the MPC it is added to (%)."""


def verdict(change: float, bound: float, resolution: list[float]) -> str:
    """"within" where `change` (%) keeps the bound; "beyond" where it breaks it and is above every change of
    the reference told a lag no identification tells apart (`resolution`, %, the same road and seed);
    "unresolved" where it breaks it but one of those changes is as large."""
    if change <= bound:
        return "within"
    return "beyond" if change > max(resolution) else "unresolved"


def run_job(job: tuple[str, int, str, SimConfig]) -> dict:
    """The metrics of one (track, seed, label, config) run (a pool task)."""
    track, seed, _, cfg = job
    return simulate(load_track(track), cfg.replace("run", seed=seed)).metrics


def write_report(out: Path, stem: str, result: dict, text: str) -> None:
    """OUT/STEM.json and OUT/STEM.md (each written whole, then renamed), and the table on stdout."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / f"{stem}.json", json.dumps(result, indent=1) + "\n")
    atomic_write_text(out / f"{stem}.md", text)
    print(text)
    print(f"wrote {out}/{stem}.json, {stem}.md in {result['seconds']} s")


def changes(runs: dict, ref: dict, seeds: list[int]) -> dict:
    """{metric: [% change of each seed]} of `runs` against `ref` ({seed: metrics})."""
    return {k: [change_percent(ref[s][k], runs[s][k]) for s in seeds] for k in METRICS}


def spread(logs_dir: str, resamples: int, seeds: list[int], tracks: list[str], workers: int) -> dict:
    cfg = SimConfig()
    _, mpc, _ = reference_configs(cfg)
    fits = resampled(training_logs([logs_dir]), resamples, seed=0)
    contenders = {"mpc": mpc}
    for i, fit in enumerate(fits):
        contenders[f"resample {i}"] = mpc.replace("mpc", **mpc_values(fit))
    for scale in LAG_SCALES + RESOLUTION_SCALES:
        contenders[f"lag x{scale:g}"] = mpc.replace("mpc", actuator_lag_tau_s=mpc.mpc.actuator_lag_tau_s * scale)
    # compare's mpc_learned_actuator row (its config does not depend on the road)
    contenders["residual"] = run_config("mpc_learned_actuator", cfg,
                                        ComparisonSpec("", residual_model_dir=str(residual_model_dir())))
    jobs = [(t, s, name, c) for t in tracks for s in seeds for name, c in contenders.items()]
    with worker_pool(workers) as pool:
        metrics = list(pool.map(run_job, jobs, chunksize=1))
    runs: dict = {}
    for (t, s, name, _), m in zip(jobs, metrics):
        if m["status"] != "completed":
            raise SystemExit(f"{name} on {t} seed {s} did not complete ({m['status']})")
        runs.setdefault(t, {}).setdefault(name, {})[s] = m
    roads = {}
    for t in tracks:
        ref = runs[t]["mpc"]
        re_id = [changes(runs[t][f"resample {i}"], ref, seeds) for i in range(resamples)]
        roads[t] = {"mpc": {k: float(np.median([ref[s][k] for s in seeds])) for k in METRICS},
                    "resamples": re_id, "residual": changes(runs[t]["residual"], ref, seeds),
                    "lag_scaled": {f"{sc:g}": changes(runs[t][f"lag x{sc:g}"], ref, seeds) for sc in LAG_SCALES}}
        roads[t]["resolution"] = {f"{sc:g}": changes(runs[t][f"lag x{sc:g}"], ref, seeds) for sc in RESOLUTION_SCALES}
    return {"logs": logs_dir, "seeds": seeds, "tracks": tracks, "period_s": cfg.control.control_period_s,
            "fits": [{k: f["fit"][k] for k in ("dead_time_s", "lag_tau_s", "gain")} | {"told": mpc_values(f)}
                     for f in fits],
            "reference": {k: getattr(mpc.mpc, k) for k in ("actuator_dead_time_s", "actuator_lag_tau_s", "actuator_gain")},
            "roads": roads}


def markdown(result: dict) -> str:
    fits = result["fits"]
    lags = [f["lag_tau_s"] for f in fits]
    gains = [f["gain"] for f in fits]
    lines = [f"{len(fits)} resamples of the training runs: lag {min(lags):.3f}-{max(lags):.3f} s, gain "
             f"{min(gains):.4f}-{max(gains):.4f} (told: lag {result['reference']['actuator_lag_tau_s']:.3f} s, gain "
             f"{result['reference']['actuator_gain']:.4f}); seeds {result['seeds'][0]}-{result['seeds'][-1]}; "
             "changes against the MPC told the committed identification, median over seeds (worst seed):", "",
             "| road | MPC max error (m) / oscillation (rad/s) | re-identified MPCs: max error | re-identified MPCs: "
             "oscillation | learned residual: max error | learned residual: oscillation |",
             "|---|---|---|---|---|---|"]
    for t, road in result["roads"].items():
        cols = []
        for k in METRICS:
            med = [float(np.median(r[k])) for r in road["resamples"]]
            worst = max(max(r[k]) for r in road["resamples"])
            cols.append(f"{min(med):+.1f} to {max(med):+.1f} % (worst {worst:+.1f})")
        for k in METRICS:
            ch = road["residual"][k]
            cols.append(f"{np.median(ch):+.1f} % (worst {max(ch):+.1f})")
        lines.append(f"| {t} | {road['mpc']['max_abs_lateral_error']:.4f} / {road['mpc']['steering_oscillation']:.3f} | "
                     + " | ".join(cols) + " |")
    lines += ["", "Each resample (median over seeds, max error / oscillation) and the committed fit with its lag scaled:", "",
              "| told | " + " | ".join(result["roads"]) + " |", "|---|" + "---|" * len(result["roads"])]
    tick = result["period_s"]
    rows = [(f"resample {i}: {f['dead_time_s'] / tick:g} ticks ({f['told']['actuator_dead_time_s'] / tick:g} told), "
             f"lag {f['lag_tau_s']:.3f} s", [road["resamples"][i] for road in result["roads"].values()])
            for i, f in enumerate(fits)]
    rows += [(f"committed fit, lag x{sc}", [road["lag_scaled"][sc] for road in result["roads"].values()])
             for sc in next(iter(result["roads"].values()))["lag_scaled"]]
    rows += [(f"committed fit, lag x{sc} (resolution)", [road["resolution"][sc] for road in result["roads"].values()])
             for sc in next(iter(result["roads"].values()))["resolution"]]
    for label, per_road in rows:
        lines.append(f"| {label} | " + " | ".join(" / ".join(f"{np.median(ch[k]):+.1f} %" for k in METRICS)
                                                  for ch in per_road) + " |")
    return "\n".join(lines + [""] + break_table(result)) + "\n"


def break_table(result: dict) -> list[str]:
    """Markdown lines: every road and seed where the residual breaks a do-no-harm bound, beside the changes
    of the MPC told the committed fit's lag at RESOLUTION_SCALES on the same road and seed."""
    names = {"max_abs_lateral_error": "max error", "steering_oscillation": "oscillation"}
    rows = []
    for t, road in result["roads"].items():
        for i, seed in enumerate(result["seeds"]):
            for k, bound in HARM_BOUNDS.items():
                ch = road["residual"][k][i]
                resolution = [r[k][i] for r in road["resolution"].values()]
                v = verdict(ch, bound, resolution)
                if v != "within":
                    rows.append(f"| {t}, {seed} | {names[k]} | {ch:+.1f} % | "
                                + ", ".join(f"{x:+.1f} %" for x in resolution) + f" | {v} |")
    scales = " / ".join(f"x{sc}" for sc in next(iter(result["roads"].values()))["resolution"])
    head = [f"Roads and seeds where the learned residual breaks a do-no-harm bound (max error "
            f"+{HARM_BOUNDS['max_abs_lateral_error']:g} %, oscillation +{HARM_BOUNDS['steering_oscillation']:g} %): "
            f"{len(rows)}, {sum(r.endswith('| beyond |') for r in rows)} beyond the resolution (every change of the "
            f"MPC told its lag {scales} on that road and seed is smaller)"]
    if not rows:
        return head
    return head + ["", f"| road, seed | metric | residual vs MPC | the MPC told its lag {scales} | verdict |",
                   "|---|---|---|---|---|", *rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--logs", default="runs/demo/collect", help="the collection the MPC's actuator was identified on")
    parser.add_argument("--resamples", type=int, default=5)
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--tracks", nargs="+", default=builtin_names_by_role("evaluation"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/identification_spread")
    args = parser.parse_args()
    if not 2 <= args.resamples <= 50:
        parser.error(f"--resamples {args.resamples} must be 2 to 50")
    check_workers(args.workers)
    t0 = time.perf_counter()
    result = spread(args.logs, args.resamples, parse_seeds(args.seeds), list(args.tracks), args.workers)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    write_report(Path(args.out), "spread", result, markdown(result))


if __name__ == "__main__":
    main()
