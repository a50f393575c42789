"""Runs the compensator gain rule of `simcar/experiments/tuning.py` over the full grid for the
default config and model; its choice is frozen in config.py.
Run: `.venv/bin/python tools/tune_compensator.py [MODEL_DIR]`.
"""
import sys

from simcar.config import SimConfig
from simcar.experiments.drive import DEFAULT_MODEL
from simcar.experiments.tuning import gain_scores

KP = (0.25, 0.5, 0.75, 1.0, 1.25)
KI = (0.0, 0.5, 2.0)
KD = (0.0, 0.02, 0.05)


def main() -> None:
    model = sys.argv[1] if len(sys.argv) > 1 else DEFAULT_MODEL
    scores = gain_scores(model, SimConfig(), KP, KI, KD, workers=2)
    for score, kp, ki, kd in sorted(scores):
        print(f"kp {kp:4.2f} ki {ki:4.2f} kd {kd:4.2f}: score {score:.3f} (2.0 = no change)")
    score, kp, ki, kd = min(scores)
    print(f"chosen: kp = {kp}, ki = {ki}, kd = {kd} (score {score:.3f})")


if __name__ == "__main__":
    main()
