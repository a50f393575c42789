"""The sensor faults' DLC rows: the delayed baseline, the paper's learned compensator on it (models/tdnn)
and the MPC (at the weights the tracker rule chose under these sensors) on the `rtk_ins` sensors, with no fault
and with each fault of simcar.sensing.faults in turn, over --seeds (medians, worst, runs that left
the road). Faults: a 4 s GNSS outage through the first lane change (6-10 s), a 0.5 m pose jump for
1 s (8-9 s), a 0.5 deg/s gyro bias step from 5 s, CAN reports stale for 1 s (7-8 s).
Prints a Markdown table (docs/sensing.md holds its output) and writes runs/sensor_faults/faults.json.
Run: `.venv/bin/python tools/sensor_faults.py [--seeds 0-4] [--workers 2]`.
"""
import argparse
import dataclasses
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from simcar.config import SimConfig
from simcar.control.learned_model import build_learned
from simcar.experiments.contenders import reference_configs
from simcar.output.json_format import write_json
from simcar.plant.tracks import load_track
from simcar.resources import default_model_dir
from simcar.sensing.faults import GnssOutage, ImuBiasStep, PoseJump, StaleReports, sensor_wrapper
from simcar.sim import simulate

ROOT = Path(__file__).resolve().parent.parent
FAULTS = {"none": [], "GNSS outage 6-10 s": [GnssOutage(6.0, 10.0)],
          "pose jump 0.5 m, 8-9 s": [PoseJump(8.0, 9.0, dx_m=0.5, dy_m=0.5)],
          "gyro bias step 0.5 deg/s from 5 s": [ImuBiasStep(5.0, bias_rad_s=math.radians(0.5))],
          "stale CAN reports 7-8 s": [StaleReports(7.0, 8.0)]}
CONTROLLERS = ("baseline", "learned", "mpc")


def one(job: tuple[str, str, int]) -> tuple[str, str, int, float, float, str, int]:
    fault, controller, seed = job
    cfg = SimConfig().replace("sensors", preset="rtk_ins")
    cfg = reference_configs(cfg)[1] if controller == "mpc" else cfg
    cfg = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, seed=seed))
    comp = build_learned(default_model_dir(), cfg) if controller == "learned" else None
    run = simulate(load_track("dlc"), cfg, compensator=comp,
                   sensor_wrapper=sensor_wrapper(FAULTS[fault], cfg.control.control_period_s))
    m = run.metrics
    return (fault, controller, seed, m["max_abs_lateral_error"], m["steering_oscillation"], run.status,
            m.get("estimator_rejected_poses", 0))


def seeds_arg(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-4"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(f, c, s) for f in FAULTS for c in CONTROLLERS for s in args.seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        runs = list(pool.map(one, jobs))
    lines = [f"DLC, `rtk_ins` sensors, seeds {args.seeds[0]}-{args.seeds[-1]}: median (worst) max |lateral error| "
             "of the truth, median oscillation, runs off the road, poses the estimator's gate rejected (median).", "",
             "| fault | " + " | ".join(f"{c} max error (m) | {c} oscillation (rad/s) | {c} off road" for c in CONTROLLERS)
             + " | rejected poses |", "|---|" + "---|---|---|" * len(CONTROLLERS) + "---|"]
    for fault in FAULTS:
        cells = []
        for c in CONTROLLERS:
            rs = [r for r in runs if r[0] == fault and r[1] == c]
            cells += [f"{statistics.median(r[3] for r in rs):.3f} ({max(r[3] for r in rs):.3f})",
                      f"{statistics.median(r[4] for r in rs):.3f}", str(sum(r[5] != 'completed' for r in rs))]
        rejected = statistics.median(r[6] for r in runs if r[0] == fault)
        lines.append(f"| {fault} | " + " | ".join(cells) + f" | {rejected:g} |")
    out = ROOT / "runs" / "sensor_faults"
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "faults.json", {"seeds": args.seeds, "runs": runs})
    print("\n".join(lines))


if __name__ == "__main__":
    main()
