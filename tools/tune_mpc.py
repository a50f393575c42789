"""Runs the tracker rule of `simcar/experiments/tuning.py` over the MPC's weights (MPC_GRID) on the RFS
training roads only: on the ideal actuator (the MPC told the ideal actuator: the no-delay row) and on
the delayed actuator at the config's dead time (the MPC told `[mpc]`'s identified model). Writes
simcar/data/tuning/mpc.json, which `simcar compare` reads.
Run: `.venv/bin/python tools/tune_mpc.py [--workers 2] [--config F.toml]`.
"""
import argparse
import json
import time

from simcar.config import load_config
from simcar.experiments.tuning import MPC_FILE, MPC_GRID, mpc_scores, plant_key, tuning_cases
from simcar.logs import atomic_write_text
from simcar.resources import data_dir


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--config", default=None)
    args = parser.parse_args()
    cfg = load_config(args.config)
    t0 = time.perf_counter()
    weights = {}
    for key, run_cfg in (("ideal", cfg.replace("actuator", ideal=True)), (f"{cfg.actuator.dead_time_s:g}", cfg)):
        scores = mpc_scores(run_cfg, args.workers)
        score, params = min(scores, key=lambda sp: (sp[0], sorted(sp[1].items())))
        weights[key] = {"params": params, "score": score,
                        "grid": [{"score": s, **g} for s, g in scores]}
        print(f"{key}: {params} score {score:.3f}", flush=True)
    table = {"rule": "simcar.experiments.tuning.mpc_scores on the training roads' tuning cases",
             "grid": {k: list(v) for k, v in MPC_GRID.items()}, "cases": [list(c) for c in tuning_cases()],
             "told": {k: getattr(cfg.mpc, k) for k in ("actuator_dead_time_s", "actuator_lag_tau_s", "actuator_gain")},
             "plant": plant_key(cfg), "weights": weights, "seconds": round(time.perf_counter() - t0, 1)}
    atomic_write_text(data_dir() / MPC_FILE, json.dumps(table, indent=1) + "\n")
    print(f"wrote {data_dir() / MPC_FILE} in {table['seconds']} s")


if __name__ == "__main__":
    main()
