"""Plug-in compensators and trackers: `--compensator module:Class` / `--tracker module:Class`
(or `path/to/file.py:Class`).

Compensators:

The interface (the `simcar.control.compensators.CommandCompensator` protocol):

- The class is constructed once per run set; its constructor may take the keyword
  arguments `cfg` (`simcar.config.SimConfig`) and/or `track` (`simcar.plant.tracks.Track`),
  by those names; any other parameter must have a default.
- `name` (str, optional): the run's label; the class name when absent.
- `columns` (tuple of str, optional): the row's columns it reads; the loop refuses, in one line, a
  column it does not log (the built-in compensators and trackers all declare theirs).
- `reset()` is called once before each run (tick 0), never during one.
- `compensate(row)` is called once per 20 Hz control tick, before the command goes to the
  delayed actuator. `row` is a fresh dict of this tick's log values by column name
  (`simcar.logs`: SI units, radians, rates in the vehicle frame; e.g. `t` s,
  `steering_wheel_angle_cmd_nominal` and `steering_wheel_angle` rad at the steering wheel,
  `vx` m/s, `yaw_rate_des` rad/s, `lateral_error` m, `path_curvature_preview` 1/m).
  It returns `(compensation_rad, predicted_error_rad)`: the term added to the nominal
  steering-wheel command (rad) and, if it has one, its prediction of the future steering
  error (rad; `math.nan` when none). A bare number is taken as the compensation.

The guard (`GuardedCompensator`) treats a plug-in like the learned model: an exception, a
malformed return or a NaN/inf compensation gives zero compensation for that tick and is
counted; every output passes the config's authority (`[compensator]` max_compensation_rad
and max_compensation_rate_rad_s). Import and construction errors are a `SimcarError`.

Trackers (the planning layer, in place of `simcar.control.tracker.PreviewTracker`):

- The class is constructed once per run; its constructor may take `track`, `cfg`,
  `speed_override_m_s` (m/s or None: the track's profile) and `speed_scale`, by those names.
- `plan(s_m, lateral_error_m, heading_error_rad, speed_m_s)` is called once per 20 Hz tick
  with the rear axle's arc length along the path (m), its signed lateral error (m, + left of
  the path), heading error (rad) and measured speed (m/s). It returns
  `(v_des_m_s, yaw_rate_des_rad_s)`: the commanded speed and yaw rate, which drive-by-wire
  turns into the nominal steering command `swa = ratio atan(L w_d / v)`.
- Or, for a controller that needs the whole state (the `simcar.control.tracker.Tracker`
  protocol): `command(obs)`, called once per tick with a dict of the columns in
  `simcar.control.tracker.OBSERVATION_COLUMNS` (pose, vx/vy at the rear axle, yaw rate, path
  errors, the measured steering-wheel angle, last tick's command). It returns
  `(v_des_m_s, yaw_rate_des_rad_s)` or `(v_des_m_s, yaw_rate_des_rad_s, swa_cmd_rad)`: with a
  third value that steering-wheel command is sent as the nominal command, drive-by-wire bypassed.
- The guard (`GuardedTracker`): an exception, a malformed or non-finite return gives that
  tick the built-in tracker's command instead, and is counted.
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
import math
import numbers
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Callable

from simcar.config import SimConfig
from simcar.control.feedforward import limit_authority
from simcar.control.tracker import PlanCommand, PreviewTracker
from simcar.errors import SimcarError
from simcar.plant.tracks import Track


def _describe(exc: BaseException) -> str:
    text = str(exc).splitlines()[0][:160] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def load_class(spec: str, option: str = "--compensator") -> type:
    """The class named by `module:Class` or `path/to/file.py:Class` (SimcarError when it cannot be had)."""
    where, sep, cls_name = spec.rpartition(":")
    if not sep or not where or not cls_name.isidentifier():
        raise SimcarError(f"{option} {spec!r} must be module:Class or path/to/file.py:Class")
    try:
        if where.endswith(".py") or "/" in where or "\\" in where:
            path = Path(where)
            if not path.is_file():
                raise SimcarError(f"{option} {spec}: file {path} does not exist")
            mod_name = f"simcar_plugin_{path.stem}_{abs(hash(str(path.resolve())))}"
            mod_spec = importlib.util.spec_from_file_location(mod_name, path)
            if mod_spec is None or mod_spec.loader is None:
                raise SimcarError(f"{option} {spec}: {path} is not a Python file")
            module = importlib.util.module_from_spec(mod_spec)
            sys.modules[mod_name] = module
            mod_spec.loader.exec_module(module)
        else:
            module = importlib.import_module(where)
    except SimcarError:
        raise
    except BaseException as exc:   # SyntaxError, ImportError, anything the module runs at import
        if isinstance(exc, KeyboardInterrupt):
            raise
        raise SimcarError(f"{option} {spec}: importing {where} failed ({_describe(exc)}); fix the plug-in") from None
    cls = getattr(module, cls_name, None)
    if not inspect.isclass(cls):
        found = sorted(n for n, v in vars(module).items() if inspect.isclass(v) and v.__module__ == module.__name__)
        raise SimcarError(f"{option} {spec}: {where} has no class {cls_name}"
                          + (f" (it has {', '.join(found)})" if found else ""))
    return cls


def instantiate(cls: type, spec: str, option: str = "--compensator", **available: Any) -> Any:
    """`cls(**the available arguments it names)`; SimcarError when construction fails."""
    try:
        params = inspect.signature(cls).parameters
    except (TypeError, ValueError):
        params = {}
    kwargs = {k: v for k, v in available.items() if k in params}
    missing = [n for n, p in params.items() if n not in kwargs and p.default is p.empty
               and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    if missing:
        raise SimcarError(f"{option} {spec}: the constructor needs {', '.join(missing)}; it may take only "
                          f"{', '.join(available)} (by name), the rest must have defaults")
    try:
        return cls(**kwargs)
    except Exception as exc:
        raise SimcarError(f"{option} {spec}: constructing {cls.__name__} failed ({_describe(exc)})") from None


class GuardedCompensator:
    """A user's compensator behind the learned model's guard; a `CommandCompensator`.

    Attributes: `faults` (ticks that got zero compensation because the plug-in raised,
    returned something malformed or non-finite, since the last `reset`), `first_fault`
    (what went wrong first, with its time) and `inner` (the user's object).
    """

    def __init__(self, inner: Any, cfg: SimConfig) -> None:
        for method in ("reset", "compensate"):
            if not callable(getattr(inner, method, None)):
                raise SimcarError(f"plug-in {type(inner).__name__} has no {method}() method; see the interface "
                                  "in simcar/integrations/plugins.py")
        self.inner = inner
        self.name = str(getattr(inner, "name", "") or type(inner).__name__)
        self.columns = tuple(getattr(inner, "columns", ()))   # optional for a plug-in: the row holds every column
        self.authority = math.nan
        self.last_spread_rad = math.nan
        self.predictor = None
        period = cfg.control.control_period_s
        self._max_step_rad = cfg.compensator.max_compensation_rate_rad_s * period
        self._max_rad = cfg.compensator.max_compensation_rad
        self.faults = 0
        self.first_fault: str | None = None
        self._out_rad = 0.0
        self._reset_failed = False

    def _fault(self, what: str, t: float | None) -> tuple[float, float]:
        self.faults += 1
        if self.first_fault is None:
            self.first_fault = what if t is None else f"at t = {t:.2f} s: {what}"
        self._out_rad = 0.0
        return 0.0, math.nan

    def reset(self) -> None:
        self.faults = 0
        self.first_fault = None
        self._out_rad = 0.0
        try:
            self.inner.reset()
            self._reset_failed = False
        except Exception as exc:
            self._reset_failed = True
            self._fault(f"reset() raised {_describe(exc)}", None)

    def compensate(self, row: dict[str, float]) -> tuple[float, float]:
        t = row.get("t")
        if self._reset_failed:
            return self._fault("reset() failed", t)
        try:
            out = self.inner.compensate(row)
            u, e_hat = (out, math.nan) if isinstance(out, numbers.Real) else out
            u, e_hat = float(u), float(e_hat)
        except Exception as exc:   # a broken plug-in must never take the car down with it
            return self._fault(f"compensate() raised {_describe(exc)}", t)
        if not math.isfinite(u):
            return self._fault(f"compensate() returned compensation {u}", t)
        self._out_rad = limit_authority(self._out_rad, u, self._max_step_rad, self._max_rad)
        return self._out_rad, e_hat

    def fault_summary(self) -> str | None:
        """One line for the user when the plug-in faulted, else None."""
        if not self.faults:
            return None
        return (f"plug-in {self.name}: {self.faults} tick(s) got zero compensation; first {self.first_fault}")


def build_compensator(spec: str, cfg: SimConfig, track: Track) -> GuardedCompensator:
    """Load, construct and guard the plug-in named by `spec` for runs on `track` with `cfg`."""
    cls = load_class(spec)
    return GuardedCompensator(instantiate(cls, spec, cfg=cfg, track=track), cfg)


class GuardedTracker:
    """A user's tracker with the built-in one as the fallback for a tick it fails (counted in `faults`)."""

    def __init__(self, inner: Any, fallback: PreviewTracker) -> None:
        self._observes = callable(getattr(inner, "command", None))
        if not self._observes and not callable(getattr(inner, "plan", None)):
            raise SimcarError(f"tracker plug-in {type(inner).__name__} has neither command(obs) nor plan() method; "
                              "see the interface in simcar/integrations/plugins.py")
        self.inner, self.fallback = inner, fallback
        self.name = str(getattr(inner, "name", "") or type(inner).__name__)
        self.columns = tuple(getattr(inner, "columns", ()))   # optional for a plug-in
        self.faults: int | None = 0
        self.first_fault: str | None = None

    def command(self, obs: Mapping[str, float]) -> PlanCommand:
        """The plug-in's (v_d, w_d[, swa_cmd]) for this tick, or the built-in tracker's when it fails."""
        try:
            if self._observes:
                out = tuple(float(x) for x in self.inner.command(dict(obs)))
            else:
                out = tuple(float(x) for x in self.inner.plan(obs["s"], obs["lateral_error"], obs["heading_error"],
                                                              obs["vx"]))
            if len(out) not in (2, 3) or (len(out) == 3 and not self._observes):
                raise ValueError(f"returned {len(out)} values; return (v_des, yaw_rate_des)"
                                 + (" or (v_des, yaw_rate_des, swa_cmd)" if self._observes else ""))
            if not all(math.isfinite(x) for x in out):
                raise ValueError(f"returned {out}")
        except Exception as exc:   # a broken tracker gets the built-in one's command for this tick
            self.faults += 1
            if self.first_fault is None:
                what = "command()" if self._observes else "plan()"
                self.first_fault = f"at s = {obs['s']:.1f} m: {what} {_describe(exc)}"
            return self.fallback.command(obs)
        v_des, w_des = out[0], out[1]
        return PlanCommand(v_des, w_des, w_des / max(v_des, 0.1), out[2] if len(out) == 3 else None)

    def fault_summary(self) -> str | None:
        """One line for the user when the tracker faulted, else None."""
        if not self.faults:
            return None
        return f"tracker plug-in {self.name}: {self.faults} tick(s) used the built-in tracker; first {self.first_fault}"


def tracker_factory(spec: str, cfg: SimConfig) -> Callable[..., GuardedTracker]:
    """A `Simulation` tracker factory that builds the plug-in named by `spec` for each run (the class
    is loaded now, so a bad spec fails before any driving)."""
    cls = load_class(spec, "--tracker")

    def build(track: Track, run_cfg: SimConfig, speed_override_m_s: float | None, speed_scale: float) -> GuardedTracker:
        inner = instantiate(cls, spec, "--tracker", track=track, cfg=run_cfg, speed_override_m_s=speed_override_m_s,
                            speed_scale=speed_scale)
        return GuardedTracker(inner, PreviewTracker(track, run_cfg, speed_override_m_s, speed_scale))
    return build
