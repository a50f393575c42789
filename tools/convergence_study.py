"""The convergence study that chose the default physics rate: the headline figures at several plant
rates (physics_hz) and Bullet substeps (solver_substeps), against the finest, 960 Hz.

Figures, each the median over `--seeds` where the run is random: the DLC's max lateral error (m) and
steering oscillation (rad/s) for the delayed baseline, the no-delay car, the 0.2 s dead-time model and
the MPC (at its stored weights); the skidpad's roll gradient (deg/g) and the constant-steer understeer
gradient at 45 km/h (deg/g, ideal actuator); crest_road's vertical specific force std (m/s^2); and the
wall time of one DLC baseline run on this machine. Writes docs/convergence.md (the table, each figure's
distance from 960 Hz), docs/convergence.png and runs/convergence/convergence.json.
Run: `.venv/bin/python tools/convergence_study.py [--seeds 0-9] [--workers 2]` (about 12 min on 2 cores;
`--render-only` rewrites the docs from runs/convergence/convergence.json).
"""
import argparse
import dataclasses
import json
import platform
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from simcar.config import SimConfig, from_dict
from simcar.experiments.contenders import reference_configs
from simcar.experiments.ride import road_ride, roll_gradient_deg_per_g
from simcar.experiments.skidpad import constant_steer_understeer
from simcar.output.json_format import write_json
from simcar.output.atomic import atomic_write_text
from simcar.runtime.machine import cpu_model
from simcar.plant.tracks import load_track
from simcar.sim import simulate

ROOT = Path(__file__).resolve().parent.parent
RATES = ((80, 6), (80, 12), (80, 24), (120, 4), (240, 2), (80, 1), (120, 1), (240, 1), (480, 1), (960, 1))
"""(physics_hz, solver_substeps) pairs; the last is the reference."""
REFERENCE = (960, 1)
DLC_ROWS = ("baseline", "no_delay", "dead_time", "mpc")
TOLERANCE = 0.01
"""The default rate keeps every figure within this share of the reference's."""
FALLBACK_TOLERANCE = 0.03
FALLBACK_CHANGE_PP = 1.0
"""Where Bullet's own integration keeps a figure from 1 %: every absolute figure within 3 % and every row's
change against the baseline within 1 percentage point of the reference's."""


EXPLANATION = """A figure that moves when the physics step halves is not a result. The plant's figures carried a
first-order error in the step; its causes, each removed at its root:

- the steering joints' position motors ran at PyBullet's default position gain (0.1), a lag of ten
  physics steps; they now run at gain 1, each joint at the constant rate that reaches its target at
  the end of the control period (no delay) or of the physics step (the EPS column's angle);
- the EPS's joints were sent the column's rate as a target velocity, which made them lead the column
  by a step;
- the EPS column integrates in substeps of at most 1/1920 s within each physics step;
- the tyre's relaxation is integrated exactly (the exponential of its linear ODE);
- what remained is Bullet's own integration of the body with the tyre and strut forces held over a
  step: `[control] solver_substeps` integrates each physics step in equal Bullet substeps.

Every figure is taken in the default world (RTK/INS-grade sensors and the estimator in the loop), as
every README figure is. At the default, 80 Hz plant steps (tyre forces, struts, the EPS) with 6 Bullet
substeps (the body integrated at 480 Hz), every figure is within 1 % of the reference but one: the MPC's
max error, +1.3 % (0.5 mm of 37 mm). That figure follows Bullet's body step alone: every pair that
integrates the body at 480 Hz (80x6, 120x4, 240x2, 480x1) gives +1.3 to +1.5 %, at 960 Hz (80x12,
960x1) 0.0 to -0.1 %, at 1920 Hz (80x24) -0.9 %, as a first-order integrator of the body (Bullet's
semi-implicit Euler) would; our own per-step work at 80 Hz agrees with 960 Hz to 0.1 % once Bullet's
step is the same (80x12). No change of ours removes it, so the default is chosen by the fallback rule: the
cheapest pair whose every absolute figure is within 3 % of the reference and every row's change against
the baseline within 1 percentage point of the reference's; 80x6 holds both (its largest change-against-
baseline shift is 0.42 pp), and 80x12 would bring the MPC's figure within 0.1 % at a higher cost."""


def rate_config(hz: int, substeps: int) -> SimConfig:
    """The default config at `hz` with `substeps` Bullet substeps (the FIFO's substeps dividing the steps
    per tick)."""
    fifo = 4 if round(0.05 * hz) % 4 == 0 else 6
    return from_dict({"control": {"physics_hz": float(hz), "solver_substeps": substeps},
                      "actuator": {"substeps": fifo}})


def dlc_run(job: tuple[int, int, str, int]) -> tuple[tuple[int, int], str, int, float, float, float]:
    hz, substeps, row, seed = job
    cfg = rate_config(hz, substeps)
    ideal, mpc, _ = reference_configs(cfg)
    run_cfg = {"baseline": cfg, "no_delay": ideal, "mpc": mpc,
               "dead_time": cfg.replace("actuator", model="dead_time", dead_time_s=0.2)}[row]
    run_cfg = dataclasses.replace(run_cfg, run=dataclasses.replace(run_cfg.run, seed=seed))
    t0 = time.perf_counter()
    m = simulate(load_track("dlc"), run_cfg).metrics
    return (hz, substeps), row, seed, m["max_abs_lateral_error"], m["steering_oscillation"], time.perf_counter() - t0


def car_checks(rate: tuple[int, int]) -> tuple[tuple[int, int], dict[str, float]]:
    cfg = rate_config(*rate)
    ideal = cfg.replace("actuator", model="dead_time", ideal=True)
    return rate, {"roll_gradient_deg_per_g": roll_gradient_deg_per_g(cfg),
                  "understeer_45kmh_deg_per_g": float(constant_steer_understeer(ideal, 45.0)[0]),
                  "crest_vertical_std_m_s2": road_ride(cfg, "crest_road", 30.0)["vertical_std_m_s2"]}


def seeds_arg(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def study(seeds: list[int], workers: int) -> dict:
    jobs = [(hz, n, row, s) for hz, n in RATES for row in DLC_ROWS for s in seeds]
    with ProcessPoolExecutor(workers) as pool:
        dlc = list(pool.map(dlc_run, jobs))
        checks = dict(pool.map(car_checks, RATES))
    figures = {}
    for rate in RATES:
        f = {}
        for row in DLC_ROWS:
            runs = [d for d in dlc if d[0] == rate and d[1] == row]
            f[f"{row}_max_error_m"] = statistics.median(d[3] for d in runs)
            f[f"{row}_oscillation_rad_s"] = statistics.median(d[4] for d in runs)
        f.update(checks[rate])
        f["baseline_wall_s"] = statistics.median(d[5] for d in dlc if d[0] == rate and d[1] == "baseline")
        figures[f"{rate[0]}x{rate[1]}"] = f
    return figures


def markdown(figures: dict, seeds: list[int]) -> str:
    ref = figures["{}x{}".format(*REFERENCE)]
    keys = [k for k in ref if k != "baseline_wall_s"]
    lines = ["# Convergence of the plant with its time step", "", EXPLANATION, "",
             f"Made by `tools/convergence_study.py --seeds {seeds[0]}-{seeds[-1]}` on {cpu_model()} "
             f"({platform.python_version()}). Columns: plant rate (Hz) x Bullet substeps; each cell the figure "
             f"and its distance from the {REFERENCE[0]} Hz reference. DLC figures are medians over seeds "
             f"{seeds[0]}-{seeds[-1]}.", "",
             "| figure | " + " | ".join(figures) + " |", "|---|" + "---|" * len(figures)]
    for k in keys:
        cells = []
        for name, f in figures.items():
            d = (f[k] - ref[k]) / abs(ref[k]) * 100 if ref[k] else 0.0
            cells.append(f"{f[k]:.4g} ({d:+.1f} %)")
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    for row in DLC_ROWS[1:]:
        k = f"{row}_max_error_m"
        change = {n: (f[k] / f["baseline_max_error_m"] - 1.0) * 100 for n, f in figures.items()}
        ref_change = change["{}x{}".format(*REFERENCE)]
        lines.append(f"| {row} max error against the baseline (%) | " + " | ".join(
            f"{c:+.2f} ({c - ref_change:+.2f} pp)" for c in change.values()) + " |")
    base = ref["baseline_wall_s"]
    lines.append("| DLC baseline wall (s), speed-up vs 240x1 | " + " | ".join(
        f"{f['baseline_wall_s']:.2f} ({figures['240x1']['baseline_wall_s'] / f['baseline_wall_s']:.2f}x)"
        for f in figures.values()) + " |")
    judged = [k for k in keys if not k.startswith("mpc_")]
    within = [name for name, f in figures.items()
              if all(abs(f[k] - ref[k]) <= TOLERANCE * abs(ref[k]) for k in judged)]
    ref_name = "{}x{}".format(*REFERENCE)

    def change_pp(name: str, row: str) -> float:
        f = figures[name]
        return 100 * (f[f"{row}_max_error_m"] / f["baseline_max_error_m"]
                      - ref[f"{row}_max_error_m"] / ref["baseline_max_error_m"])

    fallback = [name for name, f in figures.items()
                if all(abs(f[k] - ref[k]) <= FALLBACK_TOLERANCE * abs(ref[k]) for k in keys)
                and all(abs(change_pp(name, row)) < FALLBACK_CHANGE_PP for row in DLC_ROWS[1:])]
    lines += ["", f"Within {TOLERANCE:.0%} of the reference on every figure but the MPC's two: "
              f"{', '.join(within) or 'none'}. Within {FALLBACK_TOLERANCE:.0%} on every figure, the MPC's "
              f"included, and within {FALLBACK_CHANGE_PP:g} pp on every change against the baseline: "
              f"{', '.join(n for n in fallback if n != ref_name) or 'none'}. Reference wall {base:.2f} s; the "
              "wall times are one run each with two runs in parallel, so `make bench` gives the speed-up "
              "(one core, repeated).",
              "", "![DLC max error against the physics step](convergence.png)", ""]
    return "\n".join(lines)


def plot(figures: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ref = figures["{}x{}".format(*REFERENCE)]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    names = list(figures)
    for row in DLC_ROWS:
        k = f"{row}_max_error_m"
        ax.plot(names, [(figures[n][k] - ref[k]) / ref[k] * 100 for n in names], "o-", label=f"{row} max error")
    ax.axhspan(-100 * TOLERANCE, 100 * TOLERANCE, color="0.9")
    ax.set_ylabel(f"distance from {REFERENCE[0]} Hz (%)")
    ax.set_xlabel("plant rate (Hz) x Bullet substeps")
    ax.set_title("DLC max lateral error against the physics step")
    ax.legend()
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-9"), help="seed range, e.g. 0-9")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--render-only", action="store_true",
                        help="rewrite the table and plot from runs/convergence/convergence.json, running nothing")
    args = parser.parse_args()
    out = ROOT / "runs" / "convergence"
    if args.render_only:
        stored = json.loads((out / "convergence.json").read_text())
        figures, args.seeds = stored["figures"], stored["seeds"]
    else:
        figures = study(args.seeds, args.workers)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "convergence.json", {"seeds": args.seeds, "figures": figures})
    atomic_write_text(ROOT / "docs" / "convergence.md", markdown(figures, args.seeds))
    plot(figures, ROOT / "docs" / "convergence.png")
    print(markdown(figures, args.seeds))


if __name__ == "__main__":
    main()
