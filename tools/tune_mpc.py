"""Runs the tracker rule of `simcar/experiments/tuning.py` over the MPC's weights (MPC_GRID) on the RFS
training roads only: on the ideal actuator (the MPC told the ideal actuator: the no-delay row) and on
the delayed actuator at the config's dead time (the MPC told `[mpc]`'s identified model); then the gain
rule for the learned compensator on top of that MPC (models/tdnn_mpc, trained on the MPC's own runs),
over MPC_KP_GRID, and for the learned actuator residual (models/actuator_residual) in the MPC and in the
model-based compensator, over RESIDUAL_GAIN_GRID. Writes simcar/data/tuning/mpc.json, which `simcar
compare` reads.
Run: `.venv/bin/python tools/tune_mpc.py [--workers 2] [--config F.toml] [--gains-only | --weights-only]`
(`--weights-only` first on a new plant: the MPC's own collection and models need its weights; then
`--gains-only` once models/tdnn_mpc and models/actuator_residual are trained on that collection).
"""
import argparse
import json
import time

from simcar.config import load_config
from simcar.experiments.tuning import (MPC_FILE, MPC_GRID, MPC_KP_GRID, RESIDUAL_PAIRINGS, gain_scores, mpc_scores,
                                       plant_key, residual_gain_scores, table_path, tuning_cases)
from simcar.learn.nn.artifact import weights_sha256
from simcar.output.atomic import atomic_write_text
from simcar.resources import mpc_model_dir, residual_model_dir


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--config", default=None)
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--gains-only", action="store_true", help="keep the stored weights, rerun the gain rules")
    which.add_argument("--weights-only", action="store_true",
                       help="choose the weights and write them without the gain rules (which need the MPC's models)")
    args = parser.parse_args()
    cfg = load_config(args.config)
    t0 = time.perf_counter()
    path = table_path(MPC_FILE, cfg)
    if args.gains_only:
        table = json.loads(path.read_text())
        table["compensator_gains"] = mpc_gains(cfg, table, args.workers)
        table["residual_gains"] = residual_gains(cfg, table, args.workers)
        atomic_write_text(path, json.dumps(table, indent=1) + "\n")
        print(f"wrote {path} in {round(time.perf_counter() - t0, 1)} s")
        return
    weights = {}
    for key, run_cfg in (("ideal", cfg.replace("actuator", ideal=True)), (f"{cfg.actuator.dead_time_s:g}", cfg)):
        scores = mpc_scores(run_cfg, args.workers)
        score, params = min(scores, key=lambda sp: (sp[0], sorted(sp[1].items())))
        weights[key] = {"params": params, "score": score,
                        "grid": [{"score": s, **g} for s, g in scores]}
        print(f"{key}: {params} score {score:.3f}", flush=True)
    table = {"rule": "simcar.experiments.tuning.mpc_scores on the training roads' tuning cases",
             "grid": {k: list(v) for k, v in MPC_GRID.items()}, "cases": [list(c) for c in tuning_cases(cfg)],
             "told": {k: getattr(cfg.mpc, k) for k in ("actuator_dead_time_s", "actuator_lag_tau_s", "actuator_gain")},
             "plant": plant_key(cfg), "weights": weights, "seconds": round(time.perf_counter() - t0, 1)}
    if not args.weights_only:
        table["compensator_gains"] = mpc_gains(cfg, table, args.workers)
        table["residual_gains"] = residual_gains(cfg, table, args.workers)
    atomic_write_text(path, json.dumps(table, indent=1) + "\n")
    print(f"wrote {path} in {round(time.perf_counter() - t0, 1)} s")


def mpc_gains(cfg, table: dict, workers: int) -> dict:
    """The gain rule for eq. (5) on the delayed MPC (its stored weights), over MPC_KP_GRID (ki, kd 0)."""
    weights = table["weights"][f"{cfg.actuator.dead_time_s:g}"]["params"]
    mpc = cfg.replace("control", tracker="mpc").replace("mpc", **weights)
    scores = gain_scores(mpc_model_dir(), mpc, MPC_KP_GRID, (0.0,), (0.0,), workers)
    score, kp, ki, kd = min(scores)
    gains = {"kp": kp, "ki": ki, "kd": kd, "score": score, "dead_time_s": cfg.actuator.dead_time_s,
             "model_weights_sha256": weights_sha256(mpc_model_dir()),
             "grid": [{"score": s, "kp": p, "ki": i, "kd": d} for s, p, i, d in scores]}
    print(f"eq. (5) on the MPC: {gains}", flush=True)
    return gains


def residual_gains(cfg, table: dict, workers: int) -> dict:
    """The gain rule for the learned actuator residual in each of RESIDUAL_PAIRINGS (the MPC at its stored
    weights; the model-based compensator on the baseline tracker)."""
    weights = table["weights"][f"{cfg.actuator.dead_time_s:g}"]["params"]
    out = {"dead_time_s": cfg.actuator.dead_time_s, "model_weights_sha256": weights_sha256(residual_model_dir())}
    for pairing in RESIDUAL_PAIRINGS:
        scores = residual_gain_scores(cfg.replace("mpc", **weights), residual_model_dir(), pairing, workers)
        score, gain = min(scores)
        out[pairing] = {"gain": gain, "score": score, "grid": [{"score": s, "gain": g} for s, g in scores]}
        print(f"actuator residual in {pairing}: gain {gain} score {score:.3f}", flush=True)
    return out


if __name__ == "__main__":
    main()
