"""The stated rule that chose the baseline tracker's gains (then frozen in config.py).

Rule: over the grid below, take the preview-tracker settings with the lowest mean
RMS lateral error of the three RFS tracks on the ideal actuator (no delay),
among those with which the delayed car completes every RFS collection run at
every dead time the sweep studies, up to 0.30 s (without that no training data
could be collected for that actuator: the real MKZ drove these roads with its
delay). The grid keeps the feedback preview in common pure-pursuit
practice: lookahead no shorter than about the wheelbase (3 m), preview time
0.5-1.2 s. The DLC is never looked at, and no candidate is judged by how the
delayed car tracks, only whether it stays on the road.
Run: `.venv/bin/python tools/tune_baseline.py`.
"""
import itertools

import numpy as np

from simcar.experiments.collect import DEFAULT_TRACKS, TRAIN_SPEED_SCALES
from simcar.config import SimConfig
from simcar.sim import simulate
from simcar.plant.tracks import load_track

LOOKAHEAD_MIN_M = (3.0, 4.0, 5.0, 6.0)
LOOKAHEAD_TIME_S = (0.5, 0.6, 0.7, 0.8, 1.0, 1.2)
MAX_DEAD_TIME_S = 0.30


def main() -> None:
    tracks = [load_track(n) for n in DEFAULT_TRACKS]
    base = SimConfig()
    scores = []
    for lmin, lt in itertools.product(LOOKAHEAD_MIN_M, LOOKAHEAD_TIME_S):
        cfg = base.replace("control", lookahead_min_m=lmin, lookahead_time_s=lt)
        ideal = cfg.replace("actuator", ideal=True)
        rms = float(np.mean([simulate(t, ideal).metrics["rms_lateral_error"] for t in tracks]))
        scores.append((rms, lmin, lt))
    for rms, lmin, lt in sorted(scores):
        cfg = base.replace("control", lookahead_min_m=lmin, lookahead_time_s=lt)
        worst = cfg.replace("actuator", dead_time_s=MAX_DEAD_TIME_S)
        statuses = [simulate(t, worst, speed_scale=scale).status
                    for t in tracks for scale in TRAIN_SPEED_SCALES[:4]]
        ok = all(s == "completed" for s in statuses)
        print(f"lookahead_min_m {lmin:4.1f}  lookahead_time_s {lt:4.2f}  ideal mean RMS lateral error "
              f"{rms:.4f} m  delayed RFS runs {'all complete' if ok else 'leave the road'}")
        if ok:
            print(f"chosen: lookahead_min_m = {lmin}, lookahead_time_s = {lt}")
            return


if __name__ == "__main__":
    main()
