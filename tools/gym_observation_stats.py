"""Writes simcar/data/gym_observation.json: the mean and standard deviation of each column the Gymnasium
env observes (simcar.integrations.gym_env.OBSERVED), over the training runs of a collection (default:
data/collect, what `simcar collect` writes on built-in defaults). `SteeringDelayEnv(normalised=True)`
scales its observations by them.
Run: `.venv/bin/python tools/gym_observation_stats.py [LOGS]`.
"""
import sys

import numpy as np

from simcar.integrations.gym_env import OBSERVED, STATS_FILE
from simcar.output.json_format import write_json
from simcar.logs import find_logs, read_log
from simcar.resources import data_dir


def main() -> None:
    folder = sys.argv[1] if len(sys.argv) > 1 else "data/collect"
    logs = [lg for lg in (read_log(p) for p in find_logs([folder])) if lg.meta.get("split") == "train"]
    if not logs:
        raise SystemExit(f"no training runs in {folder}; run `simcar collect` first")
    stats = {}
    for col in OBSERVED:
        v = np.concatenate([np.asarray(lg[col], float) for lg in logs])
        stats[col] = {"mean": float(np.mean(v)), "std": float(np.std(v))}
    out = data_dir() / STATS_FILE
    write_json(out, {"source": f"{folder}: {len(logs)} training runs, {sum(len(lg) for lg in logs)} ticks",
                     "columns": stats})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
