"""Fault injection: what-if faults in the predictor and the steering actuator, each for a time window.

A fault is a small frozen description (kind, window [start_s, end_s), parameters).
Two wrappers put faults into a run without touching the code under test:

- `FaultyPredictor` wraps a predictor (`step(row)`, `reset()`, attributes such as
  `features`): inside a window the prediction becomes NaN (`PredictorNaN`), is
  offset by a constant (`PredictorBias`), the call raises (`PredictorError`), or
  the prediction comes from another model (`ModelSwap`: for example one trained
  on data collected with another dead time, or for another horizon). Every
  model always sees every row, so its taps stay current.
- `FaultyActuator` wraps a `SteeringActuator` (`step`, `reset`,
  `effective_delay_s`, `rejected_commands`): inside a window the steering holds
  its angle and ignores commands, then resumes from there (`StuckSteering`),
  the actuator keeps executing the last command it received before the window
  (`DroppedCommands`), or every command reaches it `extra_delay_s` late
  (`DelaySpike`; when the spike ends the backlog is skipped).

Use them with `simulate`:

    comp = LearnedCompensator(FaultyPredictor(load_predictor(model), [PredictorBias(5, 10, bias_rad=0.3)]), cfg)
    wrap = actuator_wrapper([StuckSteering(8, 9)], cfg.control.control_period_s)
    result = simulate(track, cfg, compensator=comp, actuator_wrapper=wrap)

`simulate` stores `fault_records(...)` in `meta["faults"]`: one dict per fault
with its kind, window, parameters and `count`, the control ticks it acted on.
A window starts at `start_s` and ends at `end_s` (default: never); faults that
overlap act in the order given. While stuck, the sensor reads the held angle. A predictor
fault that starts before the model's taps are full (the first `taps` ticks)
only extends its warm-up, which the compensator does not count as a fault.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields
from typing import Any, Callable, ClassVar, Sequence

from simcar.errors import SimcarError


@dataclass(frozen=True)
class Fault:
    """A fault active for start_s <= t < end_s (s of run time)."""

    start_s: float
    end_s: float = math.inf
    kind: ClassVar[str] = "fault"
    target: ClassVar[str] = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_s) and 0 <= self.start_s < self.end_s):
            raise SimcarError(f"{self.kind}: need 0 <= start_s < end_s, got {self.start_s}, {self.end_s}")

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.end_s


@dataclass(frozen=True)
class PredictorNaN(Fault):
    """The predictor returns NaN."""

    kind: ClassVar[str] = "predictor_nan"
    target: ClassVar[str] = "predictor"


@dataclass(frozen=True)
class PredictorBias(Fault):
    """The predictor's output is offset by `bias_rad` (rad at the steering wheel)."""

    bias_rad: float = 0.3
    kind: ClassVar[str] = "predictor_bias"
    target: ClassVar[str] = "predictor"


@dataclass(frozen=True)
class PredictorError(Fault):
    """The predictor raises an exception (a crashed model)."""

    kind: ClassVar[str] = "predictor_error"
    target: ClassVar[str] = "predictor"


@dataclass(frozen=True)
class ModelSwap(Fault):
    """The predictions come from `predictor` instead (e.g. a model trained for another delay)."""

    predictor: Any = field(default=None, compare=False, repr=False)
    kind: ClassVar[str] = "model_swap"
    target: ClassVar[str] = "predictor"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (hasattr(self.predictor, "step") and hasattr(self.predictor, "reset")):
            raise SimcarError("model_swap needs a predictor with step(row) and reset()")


@dataclass(frozen=True)
class StuckSteering(Fault):
    """The steering holds its angle, whatever is commanded; afterwards it resumes from there."""

    kind: ClassVar[str] = "stuck_steering"
    target: ClassVar[str] = "actuator"


@dataclass(frozen=True)
class DroppedCommands(Fault):
    """Commands are lost: the actuator keeps executing the last one it received before the window."""

    kind: ClassVar[str] = "dropped_commands"
    target: ClassVar[str] = "actuator"


@dataclass(frozen=True)
class DelaySpike(Fault):
    """Every command reaches the actuator `extra_delay_s` later than usual (a whole number of ticks)."""

    extra_delay_s: float = 0.2
    kind: ClassVar[str] = "delay_spike"
    target: ClassVar[str] = "actuator"


class InjectedFault(RuntimeError):
    """What a `PredictorError` fault raises."""


def _ticks(duration_s: float, period_s: float) -> int:
    ticks = duration_s / period_s
    if not (math.isfinite(ticks) and ticks >= 1 and abs(ticks - round(ticks)) < 1e-6):
        raise SimcarError(f"extra delay {duration_s} s must be a whole positive number of {period_s} s ticks")
    return int(round(ticks))


def _record(fault: Fault, count: int) -> dict[str, Any]:
    """kind, window (end_s None: never ends), parameters and count, JSON-ready."""
    record: dict[str, Any] = {"kind": fault.kind}
    for f in fields(fault):
        value = getattr(fault, f.name)
        if f.name == "predictor":
            record["swapped_horizon_ticks"] = getattr(value, "horizon_ticks", None)
        else:
            record[f.name] = None if value == math.inf else value
    record["count"] = int(count)
    return record


def _check_target(faults: Sequence[Fault], target: str) -> list[Fault]:
    wrong = [f.kind for f in faults if f.target != target]
    if wrong:
        raise SimcarError(f"faults {wrong} do not act on the {target}")
    return list(faults)


class FaultyPredictor:
    """A predictor with predictor faults injected; everything else is the wrapped predictor's."""

    def __init__(self, predictor: Any, faults: Sequence[Fault]) -> None:
        self.inner = predictor
        self.faults = _check_target(faults, "predictor")
        self.counts = [0] * len(self.faults)

    def __getattr__(self, name: str) -> Any:
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self) -> None:
        self.inner.reset()
        for fault in self.faults:
            if isinstance(fault, ModelSwap):
                fault.predictor.reset()
        self.counts = [0] * len(self.faults)

    def step(self, row: dict[str, float]) -> float:
        e_hat = self.inner.step(row)
        t = row["t"]
        for i, fault in enumerate(self.faults):
            other = fault.predictor.step(row) if isinstance(fault, ModelSwap) else None
            if not fault.active(t):
                continue
            self.counts[i] += 1
            if other is not None:
                e_hat = other
            elif isinstance(fault, PredictorNaN):
                e_hat = math.nan
            elif isinstance(fault, PredictorBias):
                e_hat = e_hat + fault.bias_rad
            elif isinstance(fault, PredictorError):
                raise InjectedFault(f"injected {fault.kind} at t = {t:.2f} s")
        return e_hat

    def fault_records(self) -> list[dict[str, Any]]:
        return [_record(f, n) for f, n in zip(self.faults, self.counts)]


class FaultyActuator:
    """A steering actuator with actuator faults injected. Tick k of the run is the k-th `step` call."""

    def __init__(self, actuator: Any, faults: Sequence[Fault], control_period_s: float) -> None:
        self.inner = actuator
        self.faults = _check_target(faults, "actuator")
        self.period_s = float(control_period_s)
        extra = [_ticks(f.extra_delay_s, self.period_s) for f in self.faults if isinstance(f, DelaySpike)]
        self._history: deque[float] = deque(maxlen=max(extra, default=0) + 1)
        self.reset(0.0)

    def __getattr__(self, name: str) -> Any:
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, swa_rad: float = 0.0) -> None:
        self.inner.reset(swa_rad)
        self.counts = [0] * len(self.faults)
        self._tick = 0
        self._rejected_before = 0
        self._history.clear()
        self._received: float | None = None   # last command that got through
        self._held: tuple[float, float] | None = None   # output while stuck
        self._last_out = (float(swa_rad), float(swa_rad))

    @property
    def rejected_commands(self) -> int:
        return self._rejected_before + self.inner.rejected_commands

    def step(self, cmd_swa_rad: float) -> tuple[float, float]:
        t = self._tick * self.period_s
        self._tick += 1
        self._history.append(cmd_swa_rad)
        cmd, stuck, dropping = cmd_swa_rad, False, False
        for i, fault in enumerate(self.faults):
            if not fault.active(t):
                continue
            if isinstance(fault, DelaySpike):
                lag = _ticks(fault.extra_delay_s, self.period_s)
                cmd = self._history[-1 - lag] if len(self._history) > lag else self._history[0]
            elif isinstance(fault, DroppedCommands):
                dropping = True
                if self._received is not None:
                    cmd = self._received
            elif isinstance(fault, StuckSteering):
                stuck = True
            self.counts[i] += 1
        if stuck:
            if self._held is None:
                self._held = self._last_out
            return self._held
        if self._held is not None:   # released: resume from the held angle with a settled pipeline
            self._rejected_before += self.inner.rejected_commands
            self.inner.reset(self._held[0])
            self._held = None
        if not dropping:
            self._received = cmd
        self._last_out = self.inner.step(cmd)
        return self._last_out

    def fault_records(self) -> list[dict[str, Any]]:
        return [_record(f, n) for f, n in zip(self.faults, self.counts)]


def actuator_wrapper(faults: Sequence[Fault], control_period_s: float) -> Callable[[Any], FaultyActuator]:
    """The `actuator_wrapper` for `simulate` that injects these actuator faults."""
    faults = _check_target(faults, "actuator")
    return lambda actuator: FaultyActuator(actuator, faults, control_period_s)


def fault_records(*parts: Any) -> list[dict[str, Any]]:
    """The injected faults of a run's parts (wrappers report theirs; anything else reports none)."""
    return [r for part in parts if hasattr(part, "fault_records") for r in part.fault_records()]
