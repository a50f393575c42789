"""Learning on top of a stronger MPC: the MPC told the identified actuator with its lag chosen by the
tracker rule on the training roads, and the learned actuator residual trained against what that MPC
is told (issue "Does learning add anything on top of the strongest controller?").

Steps, all on the training roads until the last: identify the actuator on the collection's training
runs (`simcar identify`); the tracker rule (simcar.experiments.tuning) over the told lag scaled by
LAG_SCALES picks the told lag; the training roads are collected with that MPC (RUNS per road, its
own closed-loop data, as tools/actuator_study.py does); an actuator residual (ENSEMBLE members) is
trained on them against the told model (the fit with the chosen lag); the gain rule chooses its gain
over RESIDUAL_GAIN_GRID. Then on each evaluation road and seed: the MPC told the identified actuator (the
compare table's reference), the MPC told the chosen lag, and that MPC with its residual.
Writes OUT/tuned_lag.json, OUT/tuned_lag.md (default runs/tuned_lag); the collection and the model
under OUT are reused on a rerun.
Run: `.venv/bin/python tools/tuned_lag_reference.py [--logs runs/demo/collect] [--seeds 0-4]
[--tracks ...] [--workers 2] [--out DIR] [--variant NAME]` (`--variant`: one of tools/actuator_study.py's
actuator variants, `--logs` its collect_baseline folder).
"""
import argparse
import math
import time
from pathlib import Path

import numpy as np
from actuator_study import VARIANTS, variant_config   # tools/, beside this file
from identification_spread import METRICS, run_job, write_report

from simcar.config import SimConfig
from simcar.experiments.collect import DEFAULT_TRACKS, collect
from simcar.experiments.contenders import reference_configs
from simcar.experiments.identify import training_logs
from simcar.experiments.run_options import parse_seeds
from simcar.experiments.tuning import residual_gain_scores, tracker_scores
from simcar.learn.actuator_id import identify, mpc_values
from simcar.learn.nn.artifact import save_artifact
from simcar.learn.nn.train import train_residual
from simcar.logs import find_logs, read_log
from simcar.metrics import change_percent
from simcar.plant.tracks import builtin_names_by_role
from simcar.runtime.pools import check_workers, worker_pool

LAG_SCALES = (0.6, 0.8, 0.87, 0.93, 1.0, 1.07, 1.15, 1.3, 1.5, 2.0)
"""The told lag's scales the tracker rule chooses from (1.0: the identified lag)."""
RUNS, ENSEMBLE = 5, 5
"""Collection runs per training road and the residual's members (tools/actuator_study.py's)."""


def with_lag(fit: dict, lag_tau_s: float, period_s: float) -> dict:
    """The fit with its first-order lag replaced (same dead time and gain)."""
    a = math.exp(-period_s / lag_tau_s)
    return dict(fit, lag_tau_s=lag_tau_s, a=a, b=fit["gain"] * (1.0 - a))


def study(logs_dir: str, seeds: list[int], tracks: list[str], workers: int, out: Path,
          variant: str | None = None) -> dict:
    """The steps of the module docstring on the default plant, or on tools/actuator_study.py's `variant`
    (its MPC told the identification of `logs_dir`, as that study's is)."""
    ident = identify(training_logs([logs_dir]))
    period = ident["period_s"]
    if variant is None:
        _, mpc, _ = reference_configs(SimConfig())   # compare's MPC row: [mpc] holds the committed identification
    else:
        _, mpc, _ = reference_configs(variant_config(VARIANTS[variant]))
        mpc = mpc.replace("mpc", **mpc_values(ident))
    lag = mpc.mpc.actuator_lag_tau_s
    rule = tracker_scores(mpc, workers, "mpc", {"actuator_lag_tau_s": tuple(lag * s for s in LAG_SCALES)})
    score, chosen = min(rule, key=lambda r: r[0])
    tuned = mpc.replace("mpc", **chosen)
    told_fit = with_lag(ident["fit"], chosen["actuator_lag_tau_s"], period)
    collect(out / "collect_mpc", list(DEFAULT_TRACKS), RUNS, tuned.replace("run", seed=0), workers=workers,
            progress=False, resume=True, test_runs_per_track=1)
    mlogs = [read_log(p) for p in find_logs([out / "collect_mpc"])]
    residual = train_residual(mlogs, told_fit, ensemble=ENSEMBLE)
    save_artifact(residual, out / "residual", force=True)
    gain_score, gain = min(residual_gain_scores(tuned, out / "residual", "mpc", workers))
    contenders = {"mpc": mpc, "tuned_lag": tuned,
                  "tuned_lag_residual": tuned.replace("mpc", actuator_residual_model=str(out / "residual"),
                                                      actuator_residual_gain=gain)}
    jobs = [(t, s, name, c) for t in tracks for s in seeds for name, c in contenders.items()]
    with worker_pool(workers) as pool:
        metrics = list(pool.map(run_job, jobs, chunksize=1))
    runs: dict = {}
    for (t, s, name, _), m in zip(jobs, metrics):
        runs.setdefault(t, {}).setdefault(name, {})[s] = {k: m[k] for k in (*METRICS, "status")}
    return {"variant": variant, "logs": logs_dir, "seeds": seeds, "tracks": tracks, "identified_lag_tau_s": lag,
            "rule": [{"scale": sc, "lag_tau_s": g["actuator_lag_tau_s"], "score": sco}
                     for sc, (sco, g) in zip(LAG_SCALES, rule)],
            "chosen_lag_tau_s": chosen["actuator_lag_tau_s"], "chosen_score": score,
            "residual_gain": gain, "residual_gain_score": gain_score,
            "residual_test_rmse_rad": residual.metrics["test"]["all"]["rmse"], "runs": runs}


def change(runs: dict, name: str, ref: str, key: str, seeds: list[int]) -> list[float]:
    """% change of run `name` against run `ref` at each seed where both completed."""
    return [change_percent(runs[ref][s][key], runs[name][s][key]) for s in seeds
            if runs[name][s]["status"] == runs[ref][s]["status"] == "completed"]


def markdown(r: dict) -> str:
    seeds = r["seeds"]
    lines = [f"Plant: {r['variant'] or 'the default'}. The tracker rule on the training roads, the told lag scaled (identified {r['identified_lag_tau_s']:.4f} s): "
             + ", ".join(f"x{x['scale']:g} {x['score']:.3f}" for x in r["rule"])
             + f"; chosen {r['chosen_lag_tau_s']:.4f} s. The residual trained against it: test RMSE "
             f"{r['residual_test_rmse_rad']:.4f} rad, the gain rule's gain {r['residual_gain']:g} (score "
             f"{r['residual_gain_score']:.3f}). Median over seeds {seeds[0]}-{seeds[-1]} (worst seed), max error / "
             "oscillation:", "",
             "| road | MPC told the identified actuator (m, rad/s) | MPC told the rule's lag vs it | its residual vs the MPC "
             "told the rule's lag |", "|---|---|---|---|"]
    for t, runs in r["runs"].items():
        ref = " / ".join(f"{np.median([runs['mpc'][s][k] for s in seeds]):.4f}" for k in METRICS)
        cols = []
        for name, against in (("tuned_lag", "mpc"), ("tuned_lag_residual", "tuned_lag")):
            cols.append(" / ".join(f"{np.median(ch):+.1f} % (worst {max(ch):+.1f})" if ch else "n/a"
                                   for ch in (change(runs, name, against, k, seeds) for k in METRICS)))
        lines.append(f"| {t} | {ref} | {cols[0]} | {cols[1]} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--logs", default="runs/demo/collect", help="the collection the MPC's actuator is identified on")
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--tracks", nargs="+", default=builtin_names_by_role("evaluation"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/tuned_lag")
    parser.add_argument("--variant", default=None, metavar="NAME",
                        help="an actuator variant of tools/actuator_study.py instead of the default plant (--logs: "
                             "its collect_baseline)")
    args = parser.parse_args()
    if args.variant is not None and args.variant not in VARIANTS:
        parser.error(f"--variant {args.variant!r} is not one of: {'; '.join(VARIANTS)}")
    check_workers(args.workers)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    result = study(args.logs, parse_seeds(args.seeds), list(args.tracks), args.workers, out, args.variant)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    write_report(out, "tuned_lag", result, markdown(result))


if __name__ == "__main__":
    main()
