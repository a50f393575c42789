"""Is the MPC's stored choice held back by the edge of MPC_GRID? In the default world the tracker rule chose
q_heading 10, r_rate 0.03, r_reference 0.001: each the largest value of its axis. This runs the same rule
(simcar/experiments/tuning.py, the training roads' tuning cases, the delayed actuator, the MPC told `[mpc]`'s
identified model) over a 3 x 3 x 3 window of the 1-3-10 series centred on that corner, then walks: while the
window's choice is at its edge on an axis, the next window is centred on the choice (at most MAX_ROUNDS
windows). Then, for information only (the DLC is an evaluation road and chooses nothing), it drives the DLC
at seeds 0-9 with the stored weights and with the last window's choice. Writes
docs/studies/2026-12-25-mpc-grid-edge.md (and runs/mpc_grid_edge.json).
Run: `.venv/bin/python tools/mpc_grid_edge.py [--workers 2]` (about 4 min a window on 2 cores).
"""
import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from simcar.config import SimConfig
from simcar.experiments.tuning import MPC_GRID, _run_case, tracker_scores, tuning_cases
from simcar.output.atomic import atomic_write_text
from simcar.runtime.pools import worker_pool
from simcar.runtime.machine import cpu_model

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / "docs" / "studies" / "2026-12-25-mpc-grid-edge.md"
MAX_ROUNDS = 4


def series_step(value: float, up: int) -> float:
    """The next (up = 1) or previous (up = -1) value of the 1-3-10 series from `value` (itself in it)."""
    decade = 10.0 ** math.floor(math.log10(value) + 1e-9)
    one = round(value / decade) == 1
    if up > 0:
        return float(f"{(3 * decade if one else 10 * decade):.3g}")
    return float(f"{(0.3 * decade if one else decade):.3g}")


def window(centre: dict[str, float]) -> dict[str, tuple[float, ...]]:
    """The 3 x 3 x 3 grid of the series around `centre`: one step below and above on every axis."""
    return {k: (series_step(v, -1), v, series_step(v, 1)) for k, v in centre.items()}


DLC_SEEDS = range(10)


def dlc_medians(cfg: SimConfig, weights: dict, workers: int) -> tuple[float, float]:
    """Median over DLC_SEEDS of the DLC's max error (m) and oscillation (rad/s), the MPC at `weights`."""
    jobs = [(cfg.replace("mpc", **weights), "dlc", 1.0, seed, None, None, None) for seed in DLC_SEEDS]
    with worker_pool(workers) as pool:   # the tuning rule's own case runner, on the DLC
        runs = list(pool.map(_run_case, jobs))
    return (float(np.median([r["max_abs_lateral_error"] for r in runs])),
            float(np.median([r["steering_oscillation"] for r in runs])))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    cfg = SimConfig().replace("control", tracker="mpc")
    t0 = time.perf_counter()
    stored = {k: getattr(cfg.mpc, k) for k in MPC_GRID}
    centre, rounds = dict(stored), []
    for _ in range(MAX_ROUNDS):
        grid = window(centre)
        scores = sorted(tracker_scores(cfg, args.workers, "mpc", grid), key=lambda sp: (sp[0], sorted(sp[1].items())))
        choice = scores[0][1]
        at_edge = [k for k, v in choice.items() if v != grid[k][1]]
        rounds.append({"grid": grid, "choice": choice, "at_edge": at_edge,
                       "scores": [{"score": sc, **g} for sc, g in scores]})
        if not at_edge:
            break
        centre = choice
    seconds = time.perf_counter() - t0
    final = rounds[-1]["choice"]
    dlc = {"stored": dlc_medians(cfg, stored, args.workers), "choice": dlc_medians(cfg, final, args.workers)}
    (ROOT / "runs").mkdir(exist_ok=True)
    atomic_write_text(ROOT / "runs" / "mpc_grid_edge.json", json.dumps(
        {"cases": len(tuning_cases(cfg)), "stored": stored, "seconds": round(seconds, 1), "dlc_medians": dlc,
         "rounds": rounds}, indent=1) + "\n")

    def text(g: dict) -> str:
        return ", ".join(f"{k} {g[k]:g}" for k in MPC_GRID)

    lines = ["# The MPC's weights at the edge of their grid (2026-12-25)", "",
             "In the default world the tracker rule chose the MPC's weights at a corner of MPC_GRID "
             f"({text(stored)}, each its axis' largest value). The same rule, on the training roads' "
             f"{len(tuning_cases(cfg))} tuning cases with the delayed actuator, over 3 x 3 x 3 windows of the "
             "1-3-10 series: the first centred on the stored choice, each next one on the last choice while that "
             "sits at its window's edge. A score of 2.0 is the window's median setting, so scores compare within a "
             "window only.", "",
             "| window | centre | choice (score) | at the window's edge | the window's centre: rank, score |",
             "|---|---|---|---|---|"]
    for i, r in enumerate(rounds):
        middle = {k: v[1] for k, v in r["grid"].items()}
        rank = next(j for j, g in enumerate(r["scores"]) if all(g[k] == middle[k] for k in MPC_GRID))
        lines.append(f"| {i + 1} | {text(middle)} | {text(r['choice'])} ({r['scores'][0]['score']:.3f}) | "
                     f"{', '.join(r['at_edge']) or 'none'} | {rank + 1} of {len(r['scores'])}, "
                     f"{r['scores'][rank]['score']:.3f} |")
    last = rounds[-1]
    verdict = ("The walk ends inside its window" if not last["at_edge"] else
               f"After {len(rounds)} windows the choice is still at the edge ({', '.join(last['at_edge'])})")
    lines += ["", f"{verdict}: {text(final)}. The stored choice is held back by MPC_GRID's edge"
              + ("." if final != stored else " only if the walk says so; here it does not."), "",
              "For information only (the DLC chooses nothing), the DLC in the default world at seeds 0-9, medians "
              f"of max error / oscillation: the stored weights {dlc['stored'][0]:.3f} m / {dlc['stored'][1]:.3f} "
              f"rad/s, the walk's choice {dlc['choice'][0]:.3f} m / {dlc['choice'][1]:.3f} rad/s.", "",
              f"Made by `.venv/bin/python tools/mpc_grid_edge.py` in {seconds / 60:.0f} min on {cpu_model()} "
              f"(Python {platform.python_version()}, 2 workers).", ""]
    atomic_write_text(STUDY, "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
