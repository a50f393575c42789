"""`simcar compare`: one scenario and noise seed, four ways.

no_delay (ideal actuator), baseline (delayed, no compensation), learned (delayed,
the paper's TDNN + eq. (5) compensator) and known_delay (delayed, a model-based
compensator told the true dead time). Writes the four logs, compare.md,
compare.json and the paper's Fig 11 (path) and Fig 12 (steering-wheel angle).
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
from simcar.logs import atomic_write_text, write_log
from simcar.metrics import change_percent, gap_closure
from simcar.figures import new_figure, save_figure
from simcar.experiments.run_options import config_from_args, speed_from_kmh
from simcar.plant.tracks import Track, load_track

RUNS = ("no_delay", "baseline", "learned", "known_delay")
LABELS = {"no_delay": "no delay", "baseline": "delayed baseline", "learned": "delayed + learned compensator",
          "known_delay": "delayed + known-delay compensator"}
PLUGIN = "plugin"
"""The run of a user's plug-in compensator (`--compensator`), beside the references."""
METRIC_KEYS = ("max_abs_lateral_error", "rms_lateral_error", "steering_oscillation")
PAPER = {"max_abs_lateral_error": -44.4, "steering_oscillation": -26.7}


def run_comparison(track: Track, cfg: SimConfig, model_dir: str | Path, speed_override_m_s: float | None = None,
                   speed_scale: float = 1.0, runs: tuple[str, ...] = RUNS,
                   plugin: str | None = None, sim_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """The runs of one comparison; returns {name: RunResult}. `plugin` (`module:Class` or
    `file.py:Class`) adds a delayed run with that compensator under the name PLUGIN;
    `sim_options` go to every `simulate` (the live GUI's plant_factory and on_tick)."""
    from simcar.experiments.drive import build_learned
    from simcar.control.compensators import KnownDelayCompensator
    from simcar.sim import simulate

    learned = build_learned(model_dir, cfg) if "learned" in runs else None   # fail before driving
    if plugin is not None:
        from simcar.integrations.plugins import build_compensator
        user = build_compensator(plugin, cfg, track)
        runs = tuple(runs) + (PLUGIN,)
    results = {}
    for name in runs:
        run_cfg = cfg.replace("actuator", ideal=True) if name == "no_delay" else cfg
        comp = {"learned": learned,
                "known_delay": KnownDelayCompensator(track, cfg, speed_override_m_s, speed_scale)
                if name == "known_delay" else None, PLUGIN: user if plugin is not None else None}.get(name)
        label = f"delayed + {user.name} (plug-in)" if name == PLUGIN else LABELS[name]
        result = simulate(track, run_cfg, speed_override_m_s=speed_override_m_s, speed_scale=speed_scale,
                          compensator=comp, label=label, extra_meta={"compare_run": name}, **(sim_options or {}))
        if comp is not None:
            result.metrics["compensator_faults"] = comp.faults
            result.meta["metrics"] = result.metrics
        if name == PLUGIN:
            result.meta["compensator_fault"] = user.fault_summary()
        results[name] = result
    return results


def summarise(results: dict[str, Any]) -> dict[str, Any]:
    """compare.json: each run's metrics, plus changes against the baseline and gap closure."""
    out: dict[str, Any] = {name: dict(r.metrics) for name, r in results.items()}
    base, ideal = out.get("baseline"), out.get("no_delay")
    for name in out:
        if name in ("baseline", "no_delay") or base is None:
            continue
        m = out[name]
        m["change_percent"] = {k: change_percent(base[k], m[k]) for k in METRIC_KEYS}
        if ideal is not None:
            m["gap_closure"] = {k: gap_closure(base[k], m[k], ideal[k]) for k in METRIC_KEYS}
    return out


def _pct(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:+.1f} %"


def run_labels(results: dict[str, Any]) -> dict[str, str]:
    """LABELS, plus the label of a plug-in run taken from its metadata."""
    return dict(LABELS, **{n: r.meta["label"] for n, r in results.items() if n == PLUGIN})


def markdown_table(summary: dict[str, Any], title: str, labels: dict[str, str] | None = None) -> str:
    lines = [f"### {title}", "",
             "| run | max \\|lateral error\\| (m) | RMS lateral error (m) | steering oscillation (rad/s) | "
             "max error vs baseline | oscillation vs baseline | gap closure (max error) | status |",
             "|---|---|---|---|---|---|---|---|"]
    labels = labels or LABELS
    for name in RUNS + (PLUGIN,):
        if name not in summary:
            continue
        m = summary[name]
        ch = m.get("change_percent", {})
        gc = m.get("gap_closure", {}).get("max_abs_lateral_error")
        lines.append(f"| {labels[name]} | {m['max_abs_lateral_error']:.3f} | {m['rms_lateral_error']:.3f} | "
                     f"{m['steering_oscillation']:.3f} | {_pct(ch.get('max_abs_lateral_error'))} | "
                     f"{_pct(ch.get('steering_oscillation'))} | "
                     f"{'n/a' if gc is None or not math.isfinite(gc) else f'{100 * gc:.0f} %'} | {m['status']} |")
    lines += ["", f"Paper (section V): max path-tracking error {PAPER['max_abs_lateral_error']} %, "
              f"steering oscillation {PAPER['steering_oscillation']} %.", ""]
    return "\n".join(lines)


def plot_comparison(results: dict[str, Any], track: Track, out_dir: Path) -> list[Path]:
    """Fig 11 (path and lateral error) and Fig 12 (steering-wheel angle)."""
    colours = {"no_delay": "0.4", "baseline": "tab:red", "learned": "tab:blue", "known_delay": "tab:green",
               PLUGIN: "tab:purple"}
    labels = run_labels(results)
    fig = new_figure(9, 6)
    ax1, ax2 = fig.subplots(2, 1)
    ax1.plot(track.xyz[:, 0], track.xyz[:, 1], "k--", lw=1, label="reference")
    for name, r in results.items():
        c = r.columns
        ax1.plot(c["x"], c["y"], color=colours[name], lw=1.2, label=labels[name])
        ax2.plot(c["s"], c["lateral_error"], color=colours[name], lw=1.2, label=labels[name])
    ax1.set(xlabel="x (m)", ylabel="y (m)", title=f"Fig 11: path tracking on {track.name}")
    ax2.set(xlabel="distance along path (m)", ylabel="lateral error (m)")
    ax1.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    paths = [save_figure(fig, out_dir / "fig11_path.png")]
    fig = new_figure(9, 4)
    ax = fig.subplots()
    for name, r in results.items():
        ax.plot(r.columns["t"], r.columns["steering_wheel_angle"], color=colours[name], lw=1.2, label=labels[name])
    ax.set(xlabel="time (s)", ylabel="steering-wheel angle (rad)", title="Fig 12: steering-wheel angle (measured)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(save_figure(fig, out_dir / "fig12_steering.png"))
    return paths


def comparison_title(track: Track, speed_kmh: float | None, cfg: SimConfig) -> str:
    speed = f"{speed_kmh:g} km/h" if speed_kmh else "track speed"
    return f"{track.name}, {speed}, dead time {cfg.actuator.dead_time_s:g} s, seed {cfg.run.seed}"


def write_comparison(results: dict[str, Any], track: Track, out_dir: Path, title: str) -> dict[str, Any]:
    """Write every run's log, compare.json and compare.md (the RUNS rows) and Figs 11-12; returns the summary."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SimcarError(f"cannot create {out_dir} ({exc.strerror}); choose a writable --out") from None
    for name, r in results.items():
        write_log(out_dir / f"{name}.parquet", r.columns, r.meta)
    summary = summarise(results)
    atomic_write_text(out_dir / "compare.json", json.dumps(json_clean(summary), indent=1))
    atomic_write_text(out_dir / "compare.md", markdown_table(summary, title, run_labels(results)))
    plot_comparison({name: results[name] for name in RUNS + (PLUGIN,) if name in results}, track, out_dir)
    return summary


def main_compare(args) -> int:
    from simcar.experiments.drive import DEFAULT_MODEL, check_output, gui_options

    cfg = config_from_args(args.config, args.seed)
    track = load_track(args.track)
    speed = speed_from_kmh(args.speed)
    video = check_output(args.video, args.force, ".mp4")
    mcap = check_output(args.mcap, args.force, ".mcap")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise SimcarError(f"--out {out} is a file; give a folder")
    results = run_comparison(track, cfg, args.model or DEFAULT_MODEL, speed, plugin=args.compensator,
                             sim_options=gui_options(args, "compare"))
    if PLUGIN in results:
        from simcar.experiments.drive import warn_plugin_faults
        warn_plugin_faults(results[PLUGIN].meta["compensator_fault"], "compare")
    title = comparison_title(track, args.speed, cfg)
    summary = write_comparison(results, track, out, title)
    if video is not None:
        from simcar.render.replay import render_logs
        render_logs([out / "baseline.parquet", out / "learned.parquet"], video,
                    labels=[LABELS["baseline"], LABELS["learned"]], ghost_paths=[out / "no_delay.parquet"],
                    force=args.force)
    if mcap is not None:
        from simcar.integrations.mcap_export import export_mcap
        export_mcap([out / f"{name}.parquet" for name in results], mcap, labels=list(results), force=args.force)
    if args.json:
        print(json.dumps(json_clean(summary)))
    else:
        print(markdown_table(summary, title, run_labels(results)))
        print(f"wrote {out}/{{{','.join(results)}}}.parquet, compare.md, compare.json, "
              "fig11_path.png, fig12_steering.png", file=sys.stderr)
    return 0


def json_clean(obj: Any) -> Any:
    """The same structure with NaN/inf as None (strict JSON)."""
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
