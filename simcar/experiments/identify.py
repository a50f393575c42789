"""`simcar identify LOGS... [--out F.json]`: fit the steering actuator (simcar.learn.actuator_id) and the
car's axle cornering stiffnesses (simcar.learn.car_id) and write actuator.json, with the `[mpc]` lines
that tell the controllers the fitted models."""
from __future__ import annotations

import sys
from pathlib import Path

from simcar.errors import SimcarError
from simcar.experiments.run_options import check_seed
from simcar.output.json_format import dumps
from simcar.config import SimConfig
from simcar.learn.actuator_id import identify, mpc_config_lines, resampled, resampled_spread, summary_lines
from simcar.learn.car_id import identify_car
from simcar.logs import find_logs, read_log
from simcar.output.atomic import atomic_write_text


MAX_RESAMPLES = 200
"""The most resamples `--resamples` takes (each is one more fit: 0.6 s on the default collection)."""


def training_logs(paths: list[str]) -> list:
    """The logs under `paths`; of a collection, the training-split runs only (held-out runs stay unseen)."""
    logs = [read_log(p) for p in find_logs(paths)]
    train = [lg for lg in logs if lg.meta.get("split", "train") == "train"]
    return train or logs


REIDENTIFY_SPEED_SCALES = (0.85, 1.15)
"""Speed scales of the recalibration drive: each training road twice (seeds 2000 and 2001, which no
collection or tuning run uses)."""
REIDENTIFY_SEEDS = (2000, 2001)


def identify_car_and_actuator(logs: list) -> dict:
    """The actuator fit with the car's beside it (`result["car"]`), told the spec sheet's mass, inertia and
    geometry (the tyres are fitted)."""
    result = identify(logs)
    told = SimConfig()
    result["car"] = identify_car(logs, told.mpc.model_mass_kg, told.mpc.yaw_inertia_kg_m2,
                                 told.vehicle.wheelbase_m - told.mpc.cg_to_rear_axle_m, told.mpc.cg_to_rear_axle_m,
                                 told.vehicle.steering_ratio)
    return result


def reidentified_mpc(cfg: SimConfig) -> dict[str, float]:
    """The `[mpc]` model values `simcar identify` gives on a short drive of cfg's own plant (its `[world]` draw):
    the baseline tracker on each training road at REIDENTIFY_SPEED_SCALES, as a practitioner recalibrates a car;
    what the MPC is told when it is re-identified on that plant."""
    from simcar.logs import Log
    from simcar.plant.tracks import builtin_names_by_role, load_track
    from simcar.sim import simulate
    from simcar.learn.actuator_id import mpc_values
    drive = cfg.replace("control", tracker="preview")
    logs = []
    for name in builtin_names_by_role("training"):
        track = load_track(name)
        for scale, seed in zip(REIDENTIFY_SPEED_SCALES, REIDENTIFY_SEEDS):
            r = simulate(track, drive.replace("run", seed=seed), speed_scale=scale, label="recalibrate")
            logs.append(Log(r.columns, r.meta))
    return mpc_values(identify_car_and_actuator(logs))


def main(args) -> int:
    if not 0 <= args.resamples <= MAX_RESAMPLES:
        raise SimcarError(f"--resamples {args.resamples} must be 0 (none) to {MAX_RESAMPLES}")
    check_seed(args.seed)
    out = Path(args.out)
    if out.exists() and not args.force:
        raise SimcarError(f"--out {out} exists; pass --force to replace it or choose another --out")
    logs = training_logs(args.logs)
    if args.max_logs is not None:
        if args.max_logs < 1:
            raise SimcarError(f"--max-logs {args.max_logs} must be at least 1")
        logs = logs[:args.max_logs]
    result = identify_car_and_actuator(logs)
    if args.resamples:
        fits = resampled(logs, args.resamples, args.seed)
        result["resampled"] = [{k: f["fit"][k] for k in ("dead_time_ticks", "remainder_ticks", "dead_time_s",
                                                         "lag_tau_s", "gain", "rmse_rad")} for f in fits]
        result["resampled_spread"] = resampled_spread(fits)
    result["mpc_config"] = mpc_config_lines(result)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, dumps(result, indent=1))
    print("\n".join(summary_lines(result)))
    print("tell the MPC (a --config file):\n  " + "\n  ".join(result["mpc_config"]))
    print(f"wrote {out}", file=sys.stderr)
    return 0
