"""A change within a run: the DLC whose road turns wet half-way (peak friction 1.0 -> 0.6 from s = 54 m, the
middle of the manoeuvre), each run against itself on the dry road. Per run: the max error on the wet part, and
how long after the road turns wet its lateral error stays outside 1.2x its dry-road envelope (plus 5 mm, the
sensors' floor), medians over seeds 0-4. Writes docs/studies/2026-12-21-wet-road.md and its figure (lateral
error against distance, seed 0).
Run: `.venv/bin/python tools/within_run_changes.py [--seeds 0-4] [--workers 2] [--friction 0.6 0.3]` (one table
per wet friction).
"""
import argparse
from pathlib import Path

import numpy as np

from simcar.config import SimConfig
from simcar.experiments.compare import LABELS
from simcar.experiments.contenders import ComparisonSpec, run_seeds
from simcar.experiments.run_options import parse_seeds
from simcar.logs import true_column
from simcar.output.atomic import atomic_write_text
from simcar.output.figures import new_figure, save_figure
from simcar.output.run_styles import mpl_colour
from simcar.plant.tracks import load_track
from simcar.resources import default_model_dir

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "studies" / "2026-12-21-wet-road.md"
WET_FROM_M = 54.0
RUNS = ("baseline", "learned", "learned_adaptive", "learned_arx", "mpc", "mpc_adaptive", "mpc_learned_adaptive")
ENVELOPE_WINDOW_S, ENVELOPE_FACTOR, FLOOR_M = 1.0, 1.2, 0.005


def recovery_s(wet, dry, period_s: float) -> float:
    """Seconds after the road turns wet until the wet run's |lateral error| is back within 1.2x the dry run's
    envelope (its running max over +-1 s, at the same distance) plus the floor, for good."""
    s_w, e_w = true_column(wet, "s"), np.abs(true_column(wet, "lateral_error"))
    s_d, e_d = true_column(dry, "s"), np.abs(true_column(dry, "lateral_error"))
    half = int(round(ENVELOPE_WINDOW_S / period_s))
    env = np.array([e_d[max(0, k - half):k + half + 1].max() for k in range(len(e_d))])
    bound = ENVELOPE_FACTOR * np.interp(s_w, s_d, env) + FLOOR_M
    start = int(np.searchsorted(s_w, WET_FROM_M))
    outside = np.nonzero(e_w[start:] > bound[start:])[0]
    return 0.0 if not outside.size else float((outside[-1] + 1) * period_s)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--friction", type=float, nargs="+", default=[0.6, 0.3])
    args = parser.parse_args()
    seeds = parse_seeds(args.seeds)
    track, cfg = load_track("dlc"), SimConfig()
    spec = ComparisonSpec(str(default_model_dir()), RUNS)
    dry = run_seeds(track, cfg, spec, seeds, args.workers)
    tables, figures = [], []
    for friction in args.friction:
        wet = run_seeds(track, cfg.replace("world", wet_from_m=WET_FROM_M, wet_friction=friction), spec, seeds,
                        args.workers)
        tables += [f"### Wet friction {friction:g}", "", *table(dry, wet, seeds, cfg.control.control_period_s), ""]
        figures.append(plot(dry, wet, seeds[0], track, friction))
    text = "\n".join([
        "# A road that turns wet half-way (2026-12-21)", "",
        f"The DLC at its speed profile, the road's peak friction 1.0 until s = {WET_FROM_M:g} m (the middle of the "
        "manoeuvre) and lower after (`[world] wet_from_m`, `wet_friction`), default world otherwise; medians over "
        f"seeds {seeds[0]}-{seeds[-1]} [min, max]. Made by `.venv/bin/python tools/within_run_changes.py`.", "",
        *tables,
        f"Recovery: the time after the road turns wet until the run's |lateral error| stays within "
        f"{ENVELOPE_FACTOR:g}x its own dry-road envelope (running max over +-{ENVELOPE_WINDOW_S:g} s) plus "
        f"{1000 * FLOOR_M:g} mm. No controller is told the road changed.", "",
        *[f"![lateral error, wet against dry]({f.name})" for f in figures], ""])
    atomic_write_text(OUT, text)
    print(text)


def table(dry, wet, seeds, period) -> list[str]:
    rows = ["| run | max error, dry (m) | max error on the wet part (m) | back within 1.2x the dry envelope after (s) |",
            "|---|---|---|---|"]
    for name in RUNS:
        dry_max = [dry[s][name].metrics["max_abs_lateral_error"] for s in seeds]
        wet_max = [float(np.max(np.abs(true_column(wet[s][name].columns, "lateral_error")[
            true_column(wet[s][name].columns, "s") >= WET_FROM_M]))) for s in seeds]
        rec = [recovery_s(wet[s][name].columns, dry[s][name].columns, period) for s in seeds]
        rows.append(f"| {LABELS[name]} | {np.median(dry_max):.3f} | {np.median(wet_max):.3f} "
                    f"[{min(wet_max):.3f}, {max(wet_max):.3f}] | {np.median(rec):.2f} [{min(rec):.2f}, {max(rec):.2f}] |")
    return rows


def plot(dry, wet, seed, track, friction):
    fig = new_figure(9, 4.5)
    ax = fig.subplots()
    for k, name in enumerate(RUNS):
        c = wet[seed][name].columns
        ax.plot(true_column(c, "s"), true_column(c, "lateral_error"), color=mpl_colour(name, k), lw=1.2,
                label=LABELS[name])
        d = dry[seed][name].columns
        ax.plot(true_column(d, "s"), true_column(d, "lateral_error"), color=mpl_colour(name, k), lw=0.7, ls=":")
    ax.axvspan(WET_FROM_M, track.length_m, color="tab:blue", alpha=0.06)
    ax.set(xlabel="distance along path (m)", ylabel="lateral error (m)",
           title=f"DLC, the road wet from s = {WET_FROM_M:g} m (friction {friction:g}; dotted: dry), seed {seed}")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return save_figure(fig, OUT.with_name(f"{OUT.stem}-{friction:g}.png"))


if __name__ == "__main__":
    main()
