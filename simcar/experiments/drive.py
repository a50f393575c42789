"""`simcar drive`: one run on one track, with or without delay or compensation."""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from simcar.control.learned_model import build_learned
from simcar.errors import SimcarError
from simcar.output.json_format import dumps
from simcar.logs import write_log
from simcar.experiments.run_options import (actuator_overrides, config_from_args, scenario, scenario_line,
                                            speed_from_kmh)
from simcar.plant.tracks import load_track
from simcar.resources import default_model_dir, paper_model_dir

DEFAULT_MODEL = default_model_dir()
PAPER_MODEL = paper_model_dir()


def check_output(path: str | None, force: bool, suffix: str) -> Path | None:
    """Refuse an output path that exists (without --force), is a folder, or cannot be written."""
    if path is None:
        return None
    out = Path(path)
    if out.is_dir():
        raise SimcarError(f"output {out} is a directory; give a file name ending in {suffix}")
    if out.exists() and not force:
        raise SimcarError(f"output {out} exists; pass --force to overwrite it")
    if out.suffix.lower() != suffix:
        raise SimcarError(f"output {out} must end in {suffix}")
    parent = out.parent if str(out.parent) else Path(".")
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK):
        raise SimcarError(f"cannot write {out}: {probe} is not a writable folder; choose another path")
    return out


def live_view(args, command: str):
    """The live GUI's LiveView for --gui (checked before driving), else None."""
    if not getattr(args, "gui", False):
        if getattr(args, "screenshot", None):
            raise SimcarError("--screenshot needs --gui")
        if getattr(args, "screenshot_every", None) is not None:
            raise SimcarError("--screenshot-every needs --gui and --screenshot")
        return None
    from simcar.integrations.gui import LiveView, check_display
    check_display(command)
    every = getattr(args, "screenshot_every", None)
    if every is not None and not args.screenshot:
        raise SimcarError("--screenshot-every needs --screenshot FILE.png")
    return LiveView(args.realtime, check_output(args.screenshot, args.force, ".png"), every)


def warn_plugin_faults(summary: str | None, command: str) -> None:
    """The plug-in's fault summary (None: no fault) as one warning line on stderr."""
    if summary:
        print(f"simcar {command}: warning: {summary}", file=sys.stderr)


def format_metrics(m: dict[str, Any]) -> str:
    return (f"max |lateral error| {m['max_abs_lateral_error']:.3f} m, RMS lateral error "
            f"{m['rms_lateral_error']:.3f} m, steering oscillation {m['steering_oscillation']:.3f} rad/s, "
            f"{m['duration']:.1f} s, {m['status']}")


def main(args) -> int:
    if args.model and not args.compensate:
        raise SimcarError("--model names the compensator's model; add --compensate (or drop --model)")
    if args.model and args.paper:
        raise SimcarError("--paper picks the paper-faithful model itself; give either --paper or --model")
    cfg = config_from_args(args.config, args.seed, args.no_delay, actuator_overrides(args), sensors=args.sensors)
    if args.world is not None:
        cfg = cfg.replace("world", preset=args.world)
    if args.plant is not None:
        cfg = cfg.replace("world", plant=args.plant)
    track = load_track(args.track)
    speed = speed_from_kmh(args.speed)
    out = check_output(args.out, args.force, ".parquet")
    video = check_output(args.video, args.force, ".mp4")
    mcap = check_output(getattr(args, "mcap", None), args.force, ".mcap")
    compensator, model = None, None
    if args.compensate or args.paper:
        model = Path(args.model) if args.model else (PAPER_MODEL if args.paper else DEFAULT_MODEL)
        compensator = build_learned(model, cfg, strict=args.strict)
    if getattr(args, "compensator", None):
        if compensator is not None:
            raise SimcarError("--compensator replaces the learned compensator; give it without --compensate/--paper")
        from simcar.integrations.plugins import build_compensator
        compensator = build_compensator(args.compensator, cfg, track)
    tracker = None
    if getattr(args, "tracker", None):
        from simcar.integrations.plugins import tracker_factory
        tracker = tracker_factory(args.tracker, cfg)
    from simcar.sim import simulate

    kind = "paper-faithful compensator" if args.paper else "learned compensator" if args.model is None \
        else f"learned compensator {model.name}"
    if getattr(args, "compensator", None):
        kind = f"{compensator.name} (plug-in)"
    label = ("no-delay" if args.no_delay else "delayed") + (f" + {kind}" if compensator else "")
    sc = scenario(track, cfg, args.speed, model.resolve() if model else None,
                  f"{compensator.name} (plug-in)" if getattr(args, "compensator", None) else None,
                  f"{args.tracker} (plug-in)" if tracker is not None else None)
    if tracker is not None:
        label += f", tracker {args.tracker.rpartition(':')[2]} (plug-in)"
    view = live_view(args, "drive")
    result = simulate(track, cfg, speed_override_m_s=speed, compensator=compensator, label=label,
                      tracker_factory=tracker, **(view.options() if view is not None else {}))
    warn_plugin_faults(result.meta.get("tracker_fault"), "drive")
    if compensator is not None:
        result.metrics["compensator_faults"] = compensator.faults
        result.meta["metrics"] = result.metrics
        warn_plugin_faults(getattr(compensator, "fault_summary", lambda: None)(), "drive")
    if out is not None:
        write_log(out, result.columns, result.meta)
    if video is not None or mcap is not None:
        with tempfile.TemporaryDirectory() as tmp:
            replay = out or write_log(Path(tmp) / "run.parquet", result.columns, result.meta)
            if video is not None:
                from simcar.render.replay import render_logs
                render_logs([replay], video, labels=[label], force=args.force, size=args.size)
            if mcap is not None:
                from simcar.integrations.mcap_export import export_mcap
                export_mcap([replay], mcap, force=args.force)
    m = result.metrics
    if args.json:
        print(dumps({**m, "label": label, "scenario": sc}))
    else:
        print(f"scenario: {scenario_line(sc)}")
        print(f"{track.name} ({label}): {format_metrics(m)}")
        if out is not None:
            print(f"log: {out}", file=sys.stderr)
    return 0 if result.status == "completed" else 1
