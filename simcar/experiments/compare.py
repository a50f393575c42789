"""`simcar compare`: one scenario, every reference, over several noise seeds (RUNS, in order; each is an
entry of simcar.output.run_registry, whose label says what it is, built and driven by
simcar.experiments.contenders; docs/results.md describes each and how it is tuned). Over many plants
(`--world`, `--plants`) each run's log is written as it finishes and `--resume` drives only what is missing.
Changes are against the delayed baseline; gap closure against the same tracker's no-delay run
(NO_DELAY_OF). Headline figures are medians over the seeds with their min-max spread. Writes every run's
log (`<run>.parquet` for the first seed, `seeds/<seed>/<run>.parquet` for all), compare.md,
compare.json and the paper's Fig 11 (path) and Fig 12 (steering-wheel angle) for the first seed.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.runtime.pools import check_workers
from simcar.logs import true_column, write_log
from simcar.output.atomic import atomic_write_text
from simcar.metrics import change_percent, gap_closure
from simcar.output.figures import new_figure, save_figure
from simcar.experiments.contenders import (PLUGIN, PLUGINS, RUNS, TRACKER_PLUGIN, ComparisonSpec, build_contenders,
                                           run_contenders, run_plants)
from simcar.experiments.run_options import (actuator_overrides, config_from_args, parse_seeds, scenario,
                                            scenario_line, speed_from_kmh)
from simcar.output.json_format import dumps
from simcar.output.run_registry import RUN_SPECS
from simcar.output.run_styles import RUN_LABELS, mpl_colour
from simcar.output.table_cells import MISSING
from simcar.plant.tracks import Track, load_track

LABELS = RUN_LABELS
NO_DELAY_OF = {name: spec.no_delay for name, spec in RUN_SPECS.items() if spec.no_delay}
"""Each run's gap end: the same tracker's run on the ideal actuator (plug-ins: the baseline tracker's)."""
FIGURE_RUNS = tuple(name for name in RUNS if RUN_SPECS[name].figures)
"""The runs Figs 11-12 draw (the others are in the table)."""
VIDEO_RUNS = tuple(name for name in RUNS if RUN_SPECS[name].video)
"""The runs `--video` shows side by side: the delayed car, the paper's fix, the field's reference."""
VIDEO_PANEL_SIZE = (854, 480)
"""One panel of `--video` (three side by side: baseline, learned compensator, MPC)."""
METRIC_KEYS = ("max_abs_lateral_error", "rms_lateral_error", "steering_oscillation")
REPORTED_KEYS = METRIC_KEYS + ("steering_oscillation_true", "oscillation_floor")
PAPER = {"max_abs_lateral_error": -44.4, "steering_oscillation": -26.7}
MAX_PLANTS = 1000
"""`--plants` at most."""
MAX_PLUGIN_FAULT_SHARE = 0.05
"""A plug-in run whose guard stepped in (an exception, a malformed or non-finite output) on more than this
share of its ticks is marked `faulty`, like a run that left the road: compare exits 1."""


def summarise(results: dict[str, Any]) -> dict[str, Any]:
    """One seed: each run's metrics, plus changes against the delayed baseline and gap closure against the
    same tracker's no-delay run (NO_DELAY_OF; a plug-in against the baseline tracker's)."""
    out: dict[str, Any] = {name: dict(r.metrics) for name, r in results.items()}
    for name in PLUGINS:
        if name in out:
            m = out[name]
            ticks = len(results[name].columns["t"])
            m["fault_share"] = (m.get("compensator_faults") or m.get("tracker_faults") or 0) / max(ticks, 1)
            m["faulty"] = m["fault_share"] > MAX_PLUGIN_FAULT_SHARE
    base = out.get("baseline")
    for name in out:
        if name == "baseline" or RUN_SPECS[name].actuator == "ideal" or base is None:
            continue
        m = out[name]
        ok = m["status"] == base["status"] == "completed"   # a change means something only then
        m["change_percent"] = {k: change_percent(base[k], m[k]) if ok else None for k in METRIC_KEYS}
        ideal = out.get(NO_DELAY_OF.get(name, ""))
        if ideal is not None:
            ok = ok and ideal["status"] == "completed"
            m["gap_closure_percent"] = {k: 100.0 * gap_closure(base[k], m[k], ideal[k]) if ok else None
                                        for k in METRIC_KEYS}
    return out


def _stats(values: list[float]) -> dict[str, float]:
    """Median, 90th percentile (linear interpolation), min and max of the finite values."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if not v.size:
        return {"median": math.nan, "p90": math.nan, "min": math.nan, "max": math.nan}
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "min": float(v.min()),
            "max": float(v.max())}


def aggregate(per_seed: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """Per run: the median and min-max over seeds of every metric, change and gap closure."""
    out: dict[str, Any] = {}
    names = [n for n in next(iter(per_seed.values()))]
    for name in names:
        rows = [s[name] for s in per_seed.values()]
        agg: dict[str, Any] = {k: _stats([r.get(k) for r in rows]) for k in REPORTED_KEYS}
        for group in ("change_percent", "gap_closure_percent"):
            if group in rows[0]:
                agg[group] = {k: _stats([r[group][k] for r in rows]) for k in METRIC_KEYS}
        agg["completed"] = sum(r["status"] == "completed" for r in rows)
        agg["off_road"] = sum(r["status"] == "off_road" for r in rows)
        if "faulty" in rows[0]:
            agg["faulty"] = sum(bool(r["faulty"]) for r in rows)
        agg["runs"] = len(rows)
        agg["statuses"] = sorted({r["status"] for r in rows})
        out[name] = agg
    return out


def _cell(stat: dict[str, float], fmt: str = "{:.3f}", unit: str = "") -> str:
    if not math.isfinite(stat["median"]):
        return MISSING
    if stat["min"] == stat["max"]:
        return fmt.format(stat["median"]) + unit
    return f"{fmt.format(stat['median'])}{unit} [{fmt.format(stat['min'])}, {fmt.format(stat['max'])}]"


def run_labels(results: dict[str, Any]) -> dict[str, str]:
    """LABELS, plus the label of a plug-in run taken from its metadata."""
    return dict(LABELS, **{n: r.meta["label"] for n, r in results.items() if n in PLUGINS})


def _table_head(title: str, columns: tuple[str, ...]) -> list[str]:
    """A compare.md table's title, header (a run column, then `columns`) and separator lines."""
    return [f"### {title}", "", "| run | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]


def _table_rows(medians: dict[str, Any]):
    """(name, figures) of each run in `medians`, in the tables' order (RUNS, the paper's model, plug-ins)."""
    return ((name, medians[name]) for name in [*RUNS, "learned_paper", *PLUGINS] if name in medians)


def markdown_table(medians: dict[str, Any], title: str, seeds: list[int], labels: dict[str, str] | None = None) -> str:
    """compare.md: medians over the seeds with [min, max], percentages against the baseline."""
    seed_text = f"seed {seeds[0]}" if len(seeds) == 1 else f"medians over seeds {seeds[0]}-{seeds[-1]} [min, max]"
    lines = _table_head(f"{title} ({seed_text})", (
        "max \\|lateral error\\| (m)", "RMS lateral error (m)", "steering oscillation (rad/s)",
        "true-angle oscillation (rad/s)", "max error vs baseline", "oscillation vs baseline",
        "gap closure, max error", "completed"))
    pct = "{:+.1f}"
    labels = labels or LABELS
    for name, m in _table_rows(medians):
        ch, gc = m.get("change_percent", {}), m.get("gap_closure_percent", {})
        lines.append(
            f"| {labels[name]} | {_cell(m['max_abs_lateral_error'])} | {_cell(m['rms_lateral_error'])} | "
            f"{_cell(m['steering_oscillation'])} | {_cell(m['steering_oscillation_true'])} | "
            f"{_cell(ch['max_abs_lateral_error'], pct, ' %') if ch else ''} | "
            f"{_cell(ch['steering_oscillation'], pct, ' %') if ch else ''} | "
            f"{_cell(gc['max_abs_lateral_error'], '{:.0f}', ' %') if gc else ''} | {m['completed']}/{m['runs']}"
            + (f", **faulty in {m['faulty']}**" if m.get("faulty") else "") + " |")
    floor = medians.get("baseline", {}).get("oscillation_floor", {}).get("median", math.nan)
    lines += ["", f"Oscillation floor: the actuator's disturbance and sensor noise alone give {floor:.3f} rad/s of "
              "measured steering rate, which no controller can remove (the no-delay run has none). Gap closure "
              "is (baseline - run) / (baseline - the same tracker's no-delay run): 100 % gives back what the "
              "delay costs that tracker, above 100 % beats that tracker on the ideal actuator.", "",
              f"Paper (section V), against its baseline: max path-tracking error {PAPER['max_abs_lateral_error']} %, "
              f"steering oscillation {PAPER['steering_oscillation']} %.", ""]
    return "\n".join(lines)


def plot_comparison(results: dict[str, Any], track: Track, out_dir: Path) -> list[Path]:
    """Fig 11 (path and lateral error) and Fig 12 (steering-wheel angle)."""
    colours = {name: mpl_colour(name, k) for k, name in enumerate(results)}
    # the no-delay run (the bar the others are measured against) dashed and on top, so no line hides it
    style = {name: ({"ls": "--", "lw": 1.6, "zorder": 4} if name == "no_delay" else {"lw": 1.2}) for name in results}
    labels = run_labels(results)
    fig = new_figure(9, 6)
    ax1, ax2 = fig.subplots(2, 1)
    ax1.plot(track.xyz[:, 0], track.xyz[:, 1], "k--", lw=1, label="reference")
    for name, r in results.items():
        c = r.columns   # the plant's truth: what the car did, not what it believed
        ax1.plot(true_column(c, "x"), true_column(c, "y"), color=colours[name], label=labels[name], **style[name])
        ax2.plot(true_column(c, "s"), true_column(c, "lateral_error"), color=colours[name], label=labels[name],
                 **style[name])
    ax1.set(xlabel="x (m)", ylabel="y (m)", title=f"Fig 11: path tracking on {track.name}")
    ax2.set(xlabel="distance along path (m)", ylabel="lateral error (m)")
    ax1.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    paths = [save_figure(fig, out_dir / "fig11_path.png")]
    fig = new_figure(9, 4)
    ax = fig.subplots()
    for name, r in results.items():
        ax.plot(r.columns["t"], r.columns["steering_wheel_angle"], color=colours[name], label=labels[name],
                **style[name])
    ax.set(xlabel="time (s)", ylabel="steering-wheel angle (rad)", title="Fig 12: steering-wheel angle (measured)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(save_figure(fig, out_dir / "fig12_steering.png"))
    return paths


def comparison_title(track: Track, speed_kmh: float | None, cfg: SimConfig) -> str:
    speed = f"{speed_kmh:g} km/h" if speed_kmh else "track speed"
    return f"{track.name}, {speed}, dead time {cfg.actuator.dead_time_s:g} s"


def write_comparison(per_seed: dict[int, dict[str, Any]], track: Track, out_dir: Path, title: str,
                     scenario: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every run's log, compare.json and compare.md (medians over seeds) and Figs 11-12 (first seed);
    returns compare.json's content."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SimcarError(f"cannot create {out_dir} ({exc.strerror}); choose a writable --out") from None
    seeds = list(per_seed)
    for seed, results in per_seed.items():
        for name, r in results.items():
            write_log(out_dir / "seeds" / str(seed) / f"{name}.parquet", r.columns, r.meta)
            if seed == seeds[0]:
                write_log(out_dir / f"{name}.parquet", r.columns, r.meta)
    summaries = {seed: summarise(results) for seed, results in per_seed.items()}
    medians = aggregate(summaries)
    data = {"scenario": dict(scenario or {}, title=title, seeds=seeds), "median": medians,
            "per_seed": {str(s): v for s, v in summaries.items()}}
    atomic_write_text(out_dir / "compare.json", dumps(data, indent=1))
    first = per_seed[seeds[0]]
    atomic_write_text(out_dir / "compare.md", markdown_table(medians, title, seeds, run_labels(first)))
    plot_comparison({name: first[name] for name in FIGURE_RUNS + PLUGINS if name in first}, track, out_dir)
    return data


def world_table(medians: dict[str, Any], title: str, plants: list[int], seeds: list[int],
                labels: dict[str, str] | None = None) -> str:
    """compare.md over many plants: per run the median, 90th percentile and worst of each figure over every
    plant x seed, its median change against the baseline and how often it left the road."""
    labels = labels or LABELS
    cases = len(plants) * len(seeds)
    lines = _table_head(f"{title} ({len(plants)} plants x seeds {seeds[0]}-{seeds[-1]}: median / p90 / worst "
                        f"over {cases} runs each)", (
                            "max \\|lateral error\\| (m)", "steering oscillation (rad/s)", "max error vs baseline",
                            "oscillation vs baseline", "left the road", "completed"))

    def three(stat: dict[str, float]) -> str:
        return MISSING if not math.isfinite(stat["median"]) else \
            f"{stat['median']:.3f} / {stat['p90']:.3f} / {stat['max']:.3f}"

    for name, m in _table_rows(medians):
        ch = m.get("change_percent", {})
        change = {k: (MISSING if not ch or not math.isfinite(ch[k]["median"]) else f"{ch[k]['median']:+.1f} %")
                  for k in ("max_abs_lateral_error", "steering_oscillation")}
        lines.append(f"| {labels[name]} | {three(m['max_abs_lateral_error'])} | {three(m['steering_oscillation'])} | "
                     f"{change['max_abs_lateral_error'] if ch else ''} | {change['steering_oscillation'] if ch else ''} | "
                     f"{m['off_road']} | {m['completed']}/{m['runs']} |")
    lines += ["", "Changes are the median over the runs of each run's change against the baseline on the same plant "
              "and seed. Each plant is one draw of the world preset (compare.json keeps each draw and its figures); "
              "the controllers are told the nominal car on every plant.", ""]
    return "\n".join(lines)


def plot_world(per_case: dict[str, dict[str, Any]], out_dir: Path, title: str) -> Path:
    """compare_world.png: each run's distribution over every plant x seed of max error and oscillation (a box
    of the quartiles, whiskers to the 5th-95th percentile, every run a dot), one colour per run."""
    names = [n for n in list(RUNS) + list(PLUGINS) if n in next(iter(per_case.values()))]
    fig = new_figure(10, 6)
    axes = fig.subplots(1, 2, sharey=True)
    rng = np.random.default_rng(0)   # the dots' jitter only
    for ax, key, xlabel in ((axes[0], "max_abs_lateral_error", "max |lateral error| (m)"),
                            (axes[1], "steering_oscillation", "steering oscillation (rad/s)")):
        for row, name in enumerate(names):
            values = np.array([c[name][key] for c in per_case.values() if math.isfinite(c[name][key])])
            if not values.size:
                continue
            colour = mpl_colour(name, row)
            ax.boxplot(values, positions=[row], orientation="horizontal", widths=0.6, whis=(5, 95), showfliers=False,
                       patch_artist=True, boxprops={"facecolor": (*colour, 0.25), "edgecolor": colour},
                       medianprops={"color": colour, "lw": 2}, whiskerprops={"color": colour},
                       capprops={"color": colour})
            ax.plot(values, row + rng.uniform(-0.2, 0.2, values.size), ".", color=colour, ms=3, alpha=0.7)
        ax.set(xlabel=xlabel)
        ax.grid(alpha=0.3, which="both")
    axes[0].set_xscale("log")   # from the MPC's millimetres to the baseline's decimetres
    from matplotlib.ticker import FixedLocator, NullFormatter, StrMethodFormatter
    axes[0].xaxis.set_major_locator(FixedLocator([0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0]))
    axes[0].xaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
    axes[0].xaxis.set_minor_formatter(NullFormatter())
    axes[0].set_yticks(range(len(names)), [LABELS.get(n, n) for n in names], fontsize=8)
    axes[0].invert_yaxis()
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, out_dir / "compare_world.png")


def write_world_comparison(per_plant: dict[int, dict[int, dict[str, Any]]], track: Track, out_dir: Path,
                           title: str, scenario: dict[str, Any] | None = None,
                           plant_logs_written: bool = False) -> dict[str, Any]:
    """A comparison over many plants: every run's log (plants/<plant>/seeds/<seed>/<run>.parquet, unless
    `plant_logs_written`, and the first plant's first seed at the top for the video and Figs 11-12),
    compare.json (each plant's draw and figures, the median / p90 / worst over every run), compare.md and
    compare_world.png; returns compare.json's content."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SimcarError(f"cannot create {out_dir} ({exc.strerror}); choose a writable --out") from None
    plants = list(per_plant)
    seeds = list(per_plant[plants[0]])
    per_case, per_plant_out = {}, {}
    for plant, per_seed in per_plant.items():
        for seed, results in per_seed.items():
            for name, r in results.items():
                if not plant_logs_written:
                    write_log(plant_log_path(out_dir, plant, seed, name), r.columns, r.meta)
                if plant == plants[0] and seed == seeds[0]:
                    write_log(out_dir / f"{name}.parquet", r.columns, r.meta)
        summaries = {seed: summarise(results) for seed, results in per_seed.items()}
        per_case.update({f"{plant}/{seed}": v for seed, v in summaries.items()})
        draw = next(iter(per_seed[seeds[0]].values())).meta.get("plant")
        per_plant_out[str(plant)] = {"draw": draw, "per_seed": {str(s): v for s, v in summaries.items()}}
    medians = aggregate(per_case)
    data = {"scenario": dict(scenario or {}, title=title, plants=plants, seeds=seeds), "median": medians,
            "per_plant": per_plant_out}
    atomic_write_text(out_dir / "compare.json", dumps(data, indent=1))
    first = per_plant[plants[0]][seeds[0]]
    atomic_write_text(out_dir / "compare.md", world_table(medians, title, plants, seeds, run_labels(first)))
    world = next(iter(first.values())).meta["plant"]["preset"]   # every run's draw names its preset
    plot_world(per_case, out_dir, f"{title}; {len(plants)} {world} plants x {len(seeds)} seeds")
    plot_comparison({name: first[name] for name in FIGURE_RUNS + PLUGINS if name in first}, track, out_dir)
    return data


PLAN_FILE = "compare_plan.json"
"""What a comparison over many plants drives (config, runs, models, plants, seeds), written before its first
run: `--resume` continues only the same plan, except that its runs, plants and seeds may change (each log
depends on its own run, plant and seed only, so a resumed comparison may add rows, plants or seeds)."""
RESUMABLE_CHANGES = ("plants", "seeds", "spec.runs")
"""The plan's fields a resumed comparison may change."""


def plant_log_path(out_dir: Path, plant: int, seed: int, name: str) -> Path:
    """Where a comparison over many plants keeps one run's log."""
    return out_dir / "plants" / str(plant) / "seeds" / str(seed) / f"{name}.parquet"


def comparison_plan(track: Track, cfg: SimConfig, spec: ComparisonSpec, plants: list[int],
                    seeds: list[int]) -> dict[str, Any]:
    """The plan of a comparison over many plants, as JSON: what must match for `--resume` to reuse its logs
    (each model folder named by its weights' SHA-256 and each stored tuning table by its own, so a model
    trained again in place or a rule run again is a new plan)."""
    import hashlib
    from dataclasses import asdict
    from simcar.learn.nn.artifact import weights_sha256
    from simcar.resources import data_dir
    spec_fields = asdict(spec)
    models = {k: weights_sha256(v) for k, v in spec_fields.items() if k.endswith("model_dir") and v}
    tables = {t.name: hashlib.sha256(t.read_bytes()).hexdigest() for t in sorted((data_dir() / "tuning").glob("*.json"))}
    config = cfg.to_dict()
    config["run"].pop("seed")   # the seeds are planned apart; the config's is the first of them
    return json.loads(dumps({"track": track.fingerprint, "config": config, "spec": spec_fields,
                             "model_weights_sha256": models, "tuning_tables_sha256": tables, "plants": plants,
                             "seeds": seeds}, digits=None))


def finished_runs(out_dir: Path, plan: dict[str, Any], names: list[str]) -> dict[tuple[int, int, str], Any]:
    """The runs of `plan` whose logs a partial comparison in out_dir already holds, keyed (plant, seed, name)."""
    from simcar.logs import read_log
    from simcar.sim import RunResult
    done = {}
    for plant in plan["plants"]:
        for seed in plan["seeds"]:
            for name in names:
                path = plant_log_path(out_dir, plant, seed, name)
                if path.exists():
                    log = read_log(path)
                    done[plant, seed, name] = RunResult(log.columns, log.meta, log.meta["metrics"])
    return done


def check_resume(out_dir: Path, plan: dict[str, Any], resume: bool, force: bool) -> bool:
    """Whether out_dir's comparison is continued (its plan matches but for RESUMABLE_CHANGES and --resume was
    passed); refuses one without --resume or --force, and a --resume whose plan differs (naming the field)."""
    path = out_dir / PLAN_FILE
    if not path.exists() or force:
        if resume and not path.exists():
            raise SimcarError(f"--resume: {out_dir} holds no comparison over many plants to continue; leave out "
                              "--resume")
        return False
    if not resume:
        raise SimcarError(f"--out {out_dir} holds a comparison over many plants; pass --resume to continue it, "
                          "--force to start again, or choose another --out")
    try:
        stored = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SimcarError(f"--resume: {path} is unreadable ({exc}); pass --force to start again") from None
    differing = _first_difference(stored, plan, skip=RESUMABLE_CHANGES)
    if differing:
        raise SimcarError(f"--resume: the comparison in {out_dir} was planned with other {differing}; run it with "
                          "the same options, or pass --force to start again")
    return True


def _first_difference(stored: Any, planned: Any, path: str = "", skip: tuple[str, ...] = ()) -> str | None:
    """The dotted name of the first field where two plans differ, the fields `skip` names aside (None: the
    same)."""
    if path in skip:
        return None
    if isinstance(stored, dict) and isinstance(planned, dict):
        for key in dict.fromkeys([*planned, *stored]):
            found = _first_difference(stored.get(key), planned.get(key), f"{path}.{key}" if path else key, skip)
            if found:
                return found
        return None
    return path if stored != planned else None


def parse_runs(text: str | None) -> tuple[str, ...]:
    """--runs NAMES: the named runs of RUNS in RUNS' order (None: all)."""
    if text is None:
        return RUNS
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in RUNS]
    if unknown or not names:
        raise SimcarError(f"--runs {text!r}: {'unknown run ' + ', '.join(unknown) if unknown else 'no run named'}; "
                          f"choose from {', '.join(RUNS)}")
    return tuple(n for n in RUNS if n in names)


def main_compare(args) -> int:
    from simcar.experiments.drive import DEFAULT_MODEL, check_output, live_view

    seeds = parse_seeds(args.seeds)
    check_workers(args.workers)
    cfg = config_from_args(args.config, seeds[0], actuator=actuator_overrides(args), sensors=args.sensors)
    if args.world is not None:
        cfg = cfg.replace("world", preset=args.world)
    if not 1 <= args.plants <= MAX_PLANTS:
        raise SimcarError(f"--plants {args.plants} must be 1 to {MAX_PLANTS}")
    if args.plants > 1 and cfg.world.preset == "nominal":
        raise SimcarError('--plants draws cars of a world preset; the "nominal" world is one car: add --world everyday '
                          "or --world adverse")
    plants = list(range(args.plants)) if args.plants > 1 else [cfg.world.plant]
    runs = parse_runs(args.runs)
    from simcar.runtime.backends import check_backend
    check_backend(args.backend, args.workers)
    track = load_track(args.track)
    speed = speed_from_kmh(args.speed)
    video = check_output(args.video, args.force, ".mp4")
    mcap = check_output(args.mcap, args.force, ".mcap")
    if video is not None and not {"no_delay", *VIDEO_RUNS} <= set(runs):
        raise SimcarError(f"--video shows {', '.join(VIDEO_RUNS)} over no_delay; add them to --runs or drop --video")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise SimcarError(f"--out {out} is a file; give a folder")
    if args.resume and len(plants) == 1:
        raise SimcarError("--resume continues a comparison over many plants; add --plants N (N > 1) or leave it out")
    if (out / "compare.json").exists() and not (args.force or args.resume):
        raise SimcarError(f"--out {out} already holds a comparison; pass --force to replace it or choose another --out")
    model = Path(args.model or DEFAULT_MODEL)
    scene = scenario(track, cfg, args.speed, model.resolve())
    # a bad model or plug-in fails here, in one line, before anything runs; each is loaded this once
    spec = ComparisonSpec(str(model), runs, speed, strict=args.strict, plugin=args.compensator, tracker=args.tracker,
                          mpc_model_dir=args.mpc_model, residual_model_dir=args.residual_model)
    contenders = build_contenders(track, cfg, spec)
    for c in contenders:
        if c.name == TRACKER_PLUGIN:
            c.tracker_factory(track, cfg, speed, 1.0)   # the plug-in tracker builds on this track
    view = live_view(args, "compare")
    if view is not None and args.workers > 1:
        raise SimcarError("--gui shows the runs of one process; leave out --workers")
    world = f"; world {cfg.world.preset}, plants {plants[0]}-{plants[-1]}" if cfg.world.preset != "nominal" else ""
    print(f"scenario: {scenario_line(scene)}; seeds {args.seeds}{world}", file=sys.stderr)
    if view is None and len(plants) > 1:
        plan = comparison_plan(track, cfg, spec, plants, seeds)
        done = finished_runs(out, plan, [c.name for c in contenders]) if check_resume(
            out, plan, args.resume, args.force) else {}
        if done:
            print(f"resuming: {len(done)} of {len(plants) * len(seeds) * len(contenders)} runs already in {out}",
                  file=sys.stderr)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SimcarError(f"cannot create {out} ({exc.strerror}); choose a writable --out") from None
        atomic_write_text(out / PLAN_FILE, dumps(plan, indent=1, digits=None))

        def keep(plant: int, seed: int, name: str, result: Any) -> None:
            write_log(plant_log_path(out, plant, seed, name), result.columns, result.meta)

        per_plant = run_plants(track, cfg, spec, plants, seeds, args.workers, args.backend,
                               progress=sys.stderr.isatty(), done=done, on_result=keep)
    elif view is None:
        per_plant = run_plants(track, cfg, spec, plants, seeds, args.workers, args.backend, progress=sys.stderr.isatty())
    else:
        per_plant = {plants[0]: {seed: run_contenders(track, contenders, seed, speed, view=view) for seed in seeds}}
    per_seed = per_plant[plants[0]]
    if PLUGIN in per_seed[seeds[0]]:
        from simcar.experiments.drive import warn_plugin_faults
        for results in per_seed.values():
            warn_plugin_faults(results[PLUGIN].meta["compensator_fault"], "compare")
    if TRACKER_PLUGIN in per_seed[seeds[0]]:
        from simcar.experiments.drive import warn_plugin_faults
        for results in per_seed.values():
            warn_plugin_faults(results[TRACKER_PLUGIN].meta["tracker_fault"], "compare")
    title = comparison_title(track, args.speed, cfg)
    if len(plants) > 1:
        data = write_world_comparison(per_plant, track, out, title, scene, plant_logs_written=True)
        cases = {f"{p}/{s}": v for p, d in data["per_plant"].items() for s, v in d["per_seed"].items()}
    else:
        data = write_comparison(per_seed, track, out, title, scene)
        cases = data["per_seed"]
    if video is not None:
        from simcar.render.replay import render_logs
        render_logs([out / f"{name}.parquet" for name in VIDEO_RUNS], video, size=VIDEO_PANEL_SIZE,
                    labels=[LABELS[name] for name in VIDEO_RUNS], ghost_paths=[out / "no_delay.parquet"],
                    force=args.force)
    if mcap is not None:
        from simcar.integrations.mcap_export import export_mcap
        first = per_seed[seeds[0]]
        export_mcap([out / f"{name}.parquet" for name in first], mcap, labels=list(first), force=args.force)
    if args.json:
        print(dumps(data))
    elif len(plants) > 1:
        print(world_table(data["median"], title, plants, seeds, run_labels(per_seed[seeds[0]])))
        print(f"wrote {out}/plants/<plant>/seeds/<seed>/<run>.parquet, compare.md, compare.json, compare_world.png, "
              "fig11_path.png, fig12_steering.png", file=sys.stderr)
    else:
        print(markdown_table(data["median"], title, seeds, run_labels(per_seed[seeds[0]])))
        print(f"wrote {out}/{{{','.join(RUNS)}}}.parquet (seed {seeds[0]}), seeds/<seed>/, compare.md, "
              "compare.json, fig11_path.png, fig12_steering.png", file=sys.stderr)
    failed = [f"{name} (seed {seed}): {m['status']}" for seed, s in cases.items()
              for name, m in s.items() if m["status"] != "completed"]
    failed += [f"{name} (seed {seed}): the plug-in faulted on {100 * m['fault_share']:.0f} % of its ticks (more than "
               f"{100 * MAX_PLUGIN_FAULT_SHARE:.0f} %)" for seed, s in cases.items()
               for name, m in s.items() if m.get("faulty")]
    if len(plants) > 1:   # on varied plants leaving the road is a result (the table counts it), not a failure
        failed = [f for f in failed if "off_road" not in f]
    if failed:
        print(f"simcar compare: {len(failed)} runs did not complete or faulted ({', '.join(failed)})", file=sys.stderr)
    return 1 if failed else 0
