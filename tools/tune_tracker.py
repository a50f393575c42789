"""Runs the tracker rule of `simcar/experiments/tuning.py`: on the delayed actuator at each dead
time the sweep studies and at the config's default dead time (the tracker retuned for the delay), and on the ideal actuator among the
settings with which the delayed car completes every tuning run at every one of those dead times
(the baseline tracker, then frozen by hand in config.py's ControlParams: the data the learned
model needs come from the delayed car, which must stay on the road). Writes
simcar/data/tuning/trackers.json (trackers_PRESET.json for a config's non-ideal [sensors] preset), which
`simcar compare` and `simcar sweep` read.
Run: `.venv/bin/python tools/tune_tracker.py [--workers 2] [--config F.toml] [--dead-times S ...]`.
"""
import argparse
import json
import math
import time

from simcar.config import load_config
from simcar.experiments.tuning import (TRACKER_GRID, TRACKERS_FILE, TUNING_SEEDS,
                                       TUNING_SPEED_SCALES, plant_key, table_path, tracker_scores, tuning_cases)
from simcar.experiments.sweep.grid import DEFAULTS as SWEEP_DEFAULTS
from simcar.output.atomic import atomic_write_text

SWEEP_DEAD_TIMES_S = tuple(SWEEP_DEFAULTS["axes"]["actuator.dead_time_s"])
"""The sweep's dead times; the config's own default is tuned for as well (compare uses it)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--config", default=None)
    parser.add_argument("--dead-times", type=float, nargs="+", metavar="S",
                        help="dead times to retune for (default: the sweep's and the config's)")
    args = parser.parse_args()
    cfg = load_config(args.config)
    t0 = time.perf_counter()
    retuned, completes = {}, None
    for dead in sorted(set(args.dead_times or SWEEP_DEAD_TIMES_S) | {cfg.actuator.dead_time_s}):
        scores = tracker_scores(cfg.replace("actuator", dead_time_s=dead), args.workers)
        score, params = min(scores, key=lambda sp: (sp[0], sorted(sp[1].items())))
        retuned[f"{dead:g}"] = {"params": params, "score": score}
        ok = {json.dumps(g, sort_keys=True) for s, g in scores if math.isfinite(s)}
        completes = ok if completes is None else completes & ok
        print(f"dead time {dead:g} s: {retuned[f'{dead:g}']}", flush=True)
    ideal_scores = tracker_scores(cfg.replace("actuator", ideal=True), args.workers)
    allowed = [(s, g) for s, g in ideal_scores if json.dumps(g, sort_keys=True) in completes]
    score, params = min(allowed, key=lambda sp: (sp[0], sorted(sp[1].items())))
    ideal = {"params": params, "score": score, "unconstrained": min(ideal_scores, key=lambda sp: sp[0])[1]}
    print(f"ideal actuator (delayed car completes every tuning run): {ideal}", flush=True)
    table = {"rule": "simcar.experiments.tuning (tracker rule)", "grid": TRACKER_GRID,
             "speed_scales": TUNING_SPEED_SCALES, "seeds": TUNING_SEEDS,
             "cases": [list(c) for c in tuning_cases(cfg)], "plant": plant_key(cfg), "ideal": ideal,
             "retuned": retuned, "wall_s": round(time.perf_counter() - t0, 1)}
    path = table_path(TRACKERS_FILE, cfg)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(table, indent=1) + "\n")
    print(f"wrote {path} ({table['wall_s']} s)")


if __name__ == "__main__":
    main()
