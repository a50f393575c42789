"""`simcar drive`: one run on one track, with or without delay or compensation."""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.jsonfmt import dumps
from simcar.logs import write_log
from simcar.experiments.run_options import (actuator_overrides, config_from_args, scenario, scenario_line,
                                            speed_from_kmh)
from simcar.plant.tracks import load_track
from simcar.resources import default_model_dir, display_path, paper_model_dir

DEFAULT_MODEL = default_model_dir()
PAPER_MODEL = paper_model_dir()
MAX_HORIZON_S = 2.0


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


_WARNED: set[str] = set()


def check_trained_on(predictor, path: Path, cfg: SimConfig, strict: bool = False) -> None:
    """Warn in one line on stderr (SimcarError with `strict`) when the run's actuator or tracker
    differs from the one the model was trained on, or when the model does not record it."""
    from simcar.learn.nn.artifact import training_mismatch

    art, path = predictor.artifact, display_path(path)
    if not art.trained_on:
        problem = f"model {path} does not record the actuator it was trained on"
    else:
        diffs = training_mismatch(art, cfg.to_dict())
        if not diffs:
            return
        problem = f"model {path} was trained with {'; '.join(diffs)}"
    if strict:
        raise SimcarError(f"{problem}; retrain it for this actuator or drop --strict")
    if problem not in _WARNED:
        _WARNED.add(problem)
        print(f"warning: {problem}; pass --strict to refuse", file=sys.stderr)


def load_compensator_predictor(model_dir: str | Path, cfg: SimConfig, strict: bool = False, check: bool = True):
    """Load a model for the loop and check it fits the run (SimcarError otherwise).

    With `check` a model trained on another actuator or tracker warns (refused with `strict`)."""
    from simcar.learn.nn.infer import load_predictor
    from simcar.sim import COLUMNS

    path = Path(model_dir)
    if not path.exists():
        raise SimcarError(f"model {path} does not exist; train one with `simcar train` or omit --model")
    predictor = load_predictor(path)
    period = cfg.control.control_period_s
    if abs(predictor.sample_period_s - period) > 1e-9:
        raise SimcarError(f"model {path} was trained at a {predictor.sample_period_s} s sample period, the run "
                          f"controls every {period} s; retrain on logs of this control period")
    unknown = [f for f in predictor.features if f not in COLUMNS]
    if unknown:
        raise SimcarError(f"model {path} needs feature(s) {', '.join(unknown)} that the simulation does not log")
    if not 1 <= predictor.horizon_ticks <= MAX_HORIZON_S / period:
        raise SimcarError(f"model {path} predicts {predictor.horizon_ticks} ticks ahead; the compensator needs "
                          f"1 to {int(MAX_HORIZON_S / period)} ticks")
    if check:
        check_trained_on(predictor, path, cfg, strict)
    return predictor


def build_learned(model_dir: str | Path, cfg: SimConfig, strict: bool = False, check: bool = True):
    from simcar.control.compensators import LearnedCompensator
    return LearnedCompensator(load_compensator_predictor(model_dir, cfg, strict, check), cfg)


def gui_options(args, command: str) -> dict[str, Any]:
    """simulate()'s plant_factory and on_tick for --gui (checked before driving), else nothing."""
    if not getattr(args, "gui", False):
        if getattr(args, "screenshot", None):
            raise SimcarError("--screenshot needs --gui")
        return {}
    from simcar.integrations.gui import LiveView, check_display
    check_display(command)
    view = LiveView(args.realtime, check_output(args.screenshot, args.force, ".png"))
    return {"plant_factory": view.plant_factory, "on_tick": view.on_tick}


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
    cfg = config_from_args(args.config, args.seed, args.no_delay, actuator_overrides(args))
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
    result = simulate(track, cfg, speed_override_m_s=speed, compensator=compensator, label=label,
                      tracker_factory=tracker, **gui_options(args, "drive"))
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
