"""The stated rule that chooses the compensator's eq. (5) gains.

Closed loop on the RFS training tracks only (the DLC is validation, as in the
paper), with the delayed actuator and the given model: over a grid of gains,
take those that minimise the mean over the runs of
`max|e_y| / max|e_y|_baseline + oscillation / oscillation_baseline` (the paper's
two headline metrics, each relative to the uncompensated run); a run that does
not complete scores infinity. `tools/tune_compensator.py` ran it over the full
grid for the default config; `simcar sweep` reruns it over kp for each dead time.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from simcar.experiments.collect import DEFAULT_TRACKS
from simcar.config import SimConfig
from simcar.plant.tracks import load_track

TUNING_SPEED_SCALES = (1.0, 1.2)


def gain_scores(model_dir: str | Path, cfg: SimConfig, kp: tuple[float, ...], ki: tuple[float, ...],
                kd: tuple[float, ...]) -> list[tuple[float, float, float, float]]:
    """(score, kp, ki, kd) for every grid point; 2.0 means no change against the baseline."""
    from simcar.experiments.drive import build_learned
    from simcar.sim import simulate

    cases = [(load_track(n), sc) for n in DEFAULT_TRACKS for sc in TUNING_SPEED_SCALES]
    baseline = [simulate(t, cfg, speed_scale=sc).metrics for t, sc in cases]
    out = []
    for p, i, d in itertools.product(kp, ki, kd):
        run_cfg = cfg.replace("compensator", kp=p, ki=i, kd=d)
        scores = []
        for (t, sc), b in zip(cases, baseline):
            m = simulate(t, run_cfg, speed_scale=sc, compensator=build_learned(model_dir, run_cfg)).metrics
            scores.append(np.inf if m["status"] != "completed" else
                          m["max_abs_lateral_error"] / b["max_abs_lateral_error"]
                          + m["steering_oscillation"] / b["steering_oscillation"])
        out.append((float(np.mean(scores)), p, i, d))
    return out


def choose_gains(model_dir: str | Path, cfg: SimConfig, kp: tuple[float, ...], ki: tuple[float, ...],
                 kd: tuple[float, ...]) -> dict[str, float]:
    """The grid point with the lowest score, as {kp, ki, kd, score}."""
    score, p, i, d = min(gain_scores(model_dir, cfg, kp, ki, kd))
    return {"kp": p, "ki": i, "kd": d, "score": score}
