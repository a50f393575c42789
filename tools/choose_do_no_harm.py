"""Chooses the learned compensator's do-no-harm stages (prediction low-pass time constant and soft
deadband, `[compensator]` in config.py) by the gain rule's score on the training roads only:
mean over runs of max|e_y| / baseline + oscillation / baseline (2.0 = no change), on each
training road at speed scales 1.0 and 1.3 (collection scales). The evaluation roads never enter.
Run: `.venv/bin/python tools/choose_do_no_harm.py [MODEL_DIR]`.
"""
import itertools
import sys
from concurrent.futures import ProcessPoolExecutor

from simcar.config import SimConfig
from simcar.experiments.collect import DEFAULT_TRACKS
from simcar.experiments.drive import DEFAULT_MODEL

FILTER_S = (0.0, 0.1, 0.15, 0.2)
DEADBAND_RAD = (0.0, 0.04, 0.06, 0.08)
SCALES = (1.0, 1.3)


def _ratio(args) -> float:
    from simcar.control.learned_model import build_learned
    from simcar.plant.tracks import load_track
    from simcar.sim import simulate
    model, track, scale, tau, band = args
    cfg = SimConfig().replace("compensator", prediction_filter_time_constant_s=tau, prediction_deadband_rad=band)
    t = load_track(track)
    b = simulate(t, cfg, speed_scale=scale).metrics
    m = simulate(t, cfg, speed_scale=scale, compensator=build_learned(model, cfg)).metrics
    if m["status"] != "completed":
        return float("inf")
    return m["max_abs_lateral_error"] / b["max_abs_lateral_error"] + m["steering_oscillation"] / b["steering_oscillation"]


def main() -> None:
    model = str(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_MODEL)
    grid = list(itertools.product(FILTER_S, DEADBAND_RAD))
    jobs = [(model, t, sc, tau, band) for tau, band in grid for t in DEFAULT_TRACKS for sc in SCALES]
    with ProcessPoolExecutor(2) as pool:
        ratios = list(pool.map(_ratio, jobs))
    per = len(DEFAULT_TRACKS) * len(SCALES)
    scores = [(sum(ratios[i * per:(i + 1) * per]) / per, tau, band) for i, (tau, band) in enumerate(grid)]
    for score, tau, band in sorted(scores):
        print(f"filter {tau:4.2f} s  deadband {band:4.2f} rad: score {score:.3f}")
    score, tau, band = min(scores)
    print(f"chosen: prediction_filter_time_constant_s = {tau}, prediction_deadband_rad = {band} (score {score:.3f})")


if __name__ == "__main__":
    main()
