"""The stated rule that chose the compensator's eq. (5) gains (then frozen in config.py).

Rule: on the RFS training tracks only (the DLC is validation, as in the paper),
closed loop with the delayed actuator and the default model, over the grid
below, take the gains that minimise the mean over the runs of
`max|e_y| / max|e_y|_baseline + oscillation / oscillation_baseline`: the
paper's two headline metrics, each relative to the uncompensated run.
Run: `.venv/bin/python tools/tune_compensator.py [MODEL_DIR]`.
"""
import itertools
import sys

import numpy as np

from simcar.collect import DEFAULT_TRACKS
from simcar.config import SimConfig
from simcar.drive import DEFAULT_MODEL, build_learned
from simcar.sim import simulate
from simcar.tracks import load_track

KP = (0.25, 0.5, 0.75, 1.0, 1.25)
KI = (0.0, 0.5, 2.0)
KD = (0.0, 0.02, 0.05)
SPEED_SCALES = (1.0, 1.2)


def main() -> None:
    model = sys.argv[1] if len(sys.argv) > 1 else DEFAULT_MODEL
    tracks = [load_track(n) for n in DEFAULT_TRACKS]
    base_cfg = SimConfig()
    cases = [(t, sc) for t in tracks for sc in SPEED_SCALES]
    baseline = [simulate(t, base_cfg, speed_scale=sc).metrics for t, sc in cases]
    best = None
    for kp, ki, kd in itertools.product(KP, KI, KD):
        cfg = base_cfg.replace("compensator", kp=kp, ki=ki, kd=kd)
        scores = []
        for (t, sc), b in zip(cases, baseline):
            m = simulate(t, cfg, speed_scale=sc, compensator=build_learned(model, cfg)).metrics
            if m["status"] != "completed":
                scores.append(np.inf)
                continue
            scores.append(m["max_abs_lateral_error"] / b["max_abs_lateral_error"]
                          + m["steering_oscillation"] / b["steering_oscillation"])
        score = float(np.mean(scores))
        print(f"kp {kp:4.2f} ki {ki:4.2f} kd {kd:4.2f}: score {score:.3f} (2.0 = no change)", flush=True)
        if best is None or score < best[0]:
            best = (score, kp, ki, kd)
    print(f"chosen: kp = {best[1]}, ki = {best[2]}, kd = {best[3]} (score {best[0]:.3f})")


if __name__ == "__main__":
    main()
