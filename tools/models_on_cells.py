"""Two models side by side on the sweep's cells at the default plant (the sweep's default tracks,
speeds and seeds: simcar.experiments.sweep.grid.DEFAULTS), the learned compensator with each model, against the same
delayed baseline. Prints each cell's max |lateral error| and how much the second model is worse
than the first, and the count of cells more than 5 % worse (issue 14's check of closed-loop
retraining: a later iteration must never be worse than the first model by more than that).
Run: `.venv/bin/python tools/models_on_cells.py FIRST_MODEL SECOND_MODEL [--workers 2]`.
"""
import argparse
import itertools
from concurrent.futures import ProcessPoolExecutor

from simcar.config import SimConfig
from simcar.experiments.sweep.grid import DEFAULTS as SWEEP_DEFAULTS
from simcar.plant.tracks import load_track

WORSE_PERCENT = 5.0


def cell(args: tuple[str, float, int, str]) -> float:
    from simcar.control.learned_model import build_learned
    from simcar.sim import simulate
    track, kmh, seed, model = args
    cfg = SimConfig().replace("run", seed=seed)
    run = simulate(load_track(track), cfg, speed_override_m_s=kmh / 3.6, compensator=build_learned(model, cfg))
    return run.metrics["max_abs_lateral_error"] if run.status == "completed" else float("inf")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("first")
    parser.add_argument("second")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    cells = list(itertools.product(SWEEP_DEFAULTS["tracks"], SWEEP_DEFAULTS["speeds_kmh"],
                                   range(SWEEP_DEFAULTS["seeds"])))
    with ProcessPoolExecutor(args.workers) as pool:
        first = list(pool.map(cell, [(*c, args.first) for c in cells]))
        second = list(pool.map(cell, [(*c, args.second) for c in cells]))
    worse = 0
    print("track             km/h  seed  first (m)  second (m)  change")
    for (track, kmh, seed), a, b in zip(cells, first, second):
        change = 100.0 * (b - a) / a
        worse += change > WORSE_PERCENT
        print(f"{track:<16}  {kmh:4.0f}  {seed:4d}  {a:9.3f}  {b:10.3f}  {change:+6.1f} %")
    print(f"{len(cells)} cells; second model more than {WORSE_PERCENT:g} % worse in {worse}; "
          f"worst {max(100.0 * (b - a) / a for a, b in zip(first, second)):+.1f} %")


if __name__ == "__main__":
    main()
