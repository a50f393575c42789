"""Is the MPC's stored choice held back by the edge of MPC_GRID? In the default world the tracker rule chose
q_heading 10, r_rate 0.03, r_reference 0.001: each the largest value of its axis. This runs the same rule
(simcar/experiments/tuning.py, the training roads' tuning cases, the delayed actuator, the MPC told `[mpc]`'s
identified model) over a grid centred on that corner, one step further out on every axis; then, for
information only (the DLC is an evaluation road and chooses nothing), drives the DLC at seeds 0-9 with the
stored weights and with this grid's choice. Writes docs/studies/2026-12-25-mpc-grid-edge.md (and
runs/mpc_grid_edge.json).
Run: `.venv/bin/python tools/mpc_grid_edge.py [--workers 2]` (about 5 min on 2 cores).
"""
import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from simcar.config import SimConfig
from simcar.experiments.tuning import MPC_GRID, tracker_scores, tuning_cases
from simcar.output.atomic import atomic_write_text
from simcar.plant.tracks import load_track
from simcar.runtime.pools import worker_pool
from simcar.runtime.machine import cpu_model

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / "docs" / "studies" / "2026-12-25-mpc-grid-edge.md"
EDGE_GRID = {"q_heading": (3.0, 10.0, 30.0), "r_rate": (0.01, 0.03, 0.1), "r_reference": (0.0001, 0.001, 0.01)}
"""Each axis: the value below the stored choice, the choice, and one step (about 3x) beyond MPC_GRID."""
DLC_SEEDS = range(10)


def _dlc_metrics(cfg: SimConfig) -> dict:
    from simcar.sim import simulate
    return simulate(load_track("dlc"), cfg).metrics


def dlc_medians(cfg: SimConfig, weights: dict, workers: int) -> tuple[float, float]:
    """Median over DLC_SEEDS of the DLC's max error (m) and oscillation (rad/s), the MPC at `weights`."""
    cfgs = [cfg.replace("mpc", **weights).replace("run", seed=s) for s in DLC_SEEDS]
    with worker_pool(workers) as pool:
        runs = list(pool.map(_dlc_metrics, cfgs))
    return (float(np.median([r["max_abs_lateral_error"] for r in runs])),
            float(np.median([r["steering_oscillation"] for r in runs])))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    cfg = SimConfig().replace("control", tracker="mpc")
    t0 = time.perf_counter()
    scores = sorted(tracker_scores(cfg, args.workers, "mpc", EDGE_GRID), key=lambda sp: (sp[0], sorted(sp[1].items())))
    seconds = time.perf_counter() - t0
    stored = {k: getattr(cfg.mpc, k) for k in EDGE_GRID}
    rank = next(i for i, (_, g) in enumerate(scores) if g == stored)
    outside = {k: v for k, v in scores[0][1].items() if v not in MPC_GRID[k]}
    dlc = {"stored": dlc_medians(cfg, stored, args.workers), "choice": dlc_medians(cfg, scores[0][1], args.workers)}
    (ROOT / "runs").mkdir(exist_ok=True)
    atomic_write_text(ROOT / "runs" / "mpc_grid_edge.json", json.dumps(
        {"grid": EDGE_GRID, "cases": len(tuning_cases(cfg)), "stored": stored, "seconds": round(seconds, 1), "dlc_medians": dlc,
         "scores": [{"score": s, **g} for s, g in scores]}, indent=1) + "\n")
    verdict = (f"The rule's choice on this grid lies outside MPC_GRID ({', '.join(f'{k} {v:g}' for k, v in outside.items())}): "
               "the stored MPC is held back by the grid's edge." if outside else
               "The rule's choice on this grid lies inside MPC_GRID: the grid's edge does not hold the stored MPC back.")
    lines = ["# The MPC's weights at the edge of their grid (2026-12-25)", "",
             "In the default world the tracker rule chose the MPC's weights at a corner of MPC_GRID (q_heading "
             f"{stored['q_heading']:g}, r_rate {stored['r_rate']:g}, r_reference {stored['r_reference']:g}, each "
             "its axis' largest value). The same rule over a grid one step further out on every axis, on the "
             f"training roads' {len(tuning_cases(cfg))} tuning cases with the delayed actuator (a score of 2.0 is "
             "this grid's median setting, so the scores are not those of simcar/data/tuning/):", "",
             "| rank | q_heading | r_rate | r_reference | score |", "|---|---|---|---|---|"]
    for i, (s, g) in enumerate(scores[:10]):
        mark = " (stored)" if g == stored else ""
        lines.append(f"| {i + 1}{mark} | {g['q_heading']:g} | {g['r_rate']:g} | {g['r_reference']:g} | {s:.3f} |")
    if rank >= 10:
        s, g = scores[rank]
        lines.append(f"| {rank + 1} (stored) | {g['q_heading']:g} | {g['r_rate']:g} | {g['r_reference']:g} | {s:.3f} |")
    at_edge = [k for k, v in scores[0][1].items() if v in (min(EDGE_GRID[k]), max(EDGE_GRID[k])) and k in outside]
    if at_edge:
        verdict += (f" That choice is again at this grid's edge ({', '.join(at_edge)}): the rule's own optimum may lie "
                    "further out still.")
    lines += ["", f"{verdict} The stored choice ranks {rank + 1} of {len(scores)} here.", "",
              "For information only (the DLC chooses nothing), the DLC in the default world at seeds 0-9, medians "
              "of max error / oscillation: the stored weights "
              f"{dlc['stored'][0]:.3f} m / {dlc['stored'][1]:.3f} rad/s, this grid's choice "
              f"{dlc['choice'][0]:.3f} m / {dlc['choice'][1]:.3f} rad/s.", "",
              f"Made by `.venv/bin/python tools/mpc_grid_edge.py` in {seconds / 60:.0f} min on {cpu_model()} "
              f"(Python {platform.python_version()}, 2 workers).", ""]
    atomic_write_text(STUDY, "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
