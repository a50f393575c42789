"""Sensor faults, each for a window of run time: what the estimator must ride through.

- `GnssOutage`: no new pose fix (under a bridge, in a tunnel); the estimator dead-reckons on the gyro,
  the wheel speeds and its model, and its covariance grows.
- `PoseJump`: the pose is offset by (dx, dy) metres, as multipath gives near buildings; the estimator's
  innovation gate should reject it.
- `ImuBiasStep`: the gyro's bias steps by `bias_rad_s` (a temperature change, a knock); the estimator's
  bias state has to follow.
- `StaleReports`: the CAN reports (wheel speeds, yaw rate) stop updating and repeat their last value,
  their time stamps unchanged (`Measurement.reports_fresh` False): the estimator stops fusing the gyro.

`FaultySensors(sensors, faults)` wraps a `simcar.sensing.sensors.Sensors`; `simulate(...,
sensor_wrapper=sensor_wrapper([...]))` puts it in a run. A window is [start_s, end_s) of run time;
`counts` holds how many ticks each fault acted on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Sequence

from simcar.errors import SimcarError
from simcar.sensing.sensors import Measurement, Sensors


@dataclass(frozen=True)
class SensorFault:
    """A sensor fault active for start_s <= t < end_s (s of run time)."""

    start_s: float
    end_s: float = math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_s) and 0 <= self.start_s < self.end_s):
            raise SimcarError(f"{type(self).__name__}: need 0 <= start_s < end_s, got {self.start_s}, {self.end_s}")

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.end_s

    def apply(self, m: Measurement, last: Measurement | None) -> Measurement:
        raise NotImplementedError


@dataclass(frozen=True)
class GnssOutage(SensorFault):
    def apply(self, m: Measurement, last: Measurement | None) -> Measurement:
        if last is None:
            return m
        return replace(m, x_m=last.x_m, y_m=last.y_m, yaw_rad=last.yaw_rad, pose_fresh=False)


@dataclass(frozen=True)
class PoseJump(SensorFault):
    dx_m: float = 0.5
    dy_m: float = 0.5

    def apply(self, m: Measurement, last: Measurement | None) -> Measurement:
        return replace(m, x_m=m.x_m + self.dx_m, y_m=m.y_m + self.dy_m)


@dataclass(frozen=True)
class ImuBiasStep(SensorFault):
    bias_rad_s: float = math.radians(0.5)

    def apply(self, m: Measurement, last: Measurement | None) -> Measurement:
        return replace(m, yaw_rate_rad_s=m.yaw_rate_rad_s + self.bias_rad_s)


@dataclass(frozen=True)
class StaleReports(SensorFault):
    def apply(self, m: Measurement, last: Measurement | None) -> Measurement:
        if last is None:
            return m
        return replace(m, wheel_speed_rad_s=last.wheel_speed_rad_s, yaw_rate_rad_s=last.yaw_rate_rad_s,
                       reports_fresh=False)


class FaultySensors:
    """`sensors` with `faults` applied in order to each tick's measurement (ticks of `period_s`)."""

    def __init__(self, sensors: Sensors, faults: Sequence[SensorFault], period_s: float) -> None:
        self._sensors, self.faults, self._period_s = sensors, tuple(faults), period_s
        self.counts = [0] * len(self.faults)
        self._last: Measurement | None = None
        self._tick = 0

    def __getattr__(self, name: str):
        return getattr(self._sensors, name)

    def measure(self, *args, **kwargs) -> Measurement:
        m = self._sensors.measure(*args, **kwargs)
        t = self._tick * self._period_s
        self._tick += 1
        for i, fault in enumerate(self.faults):
            if fault.active(t):
                m = fault.apply(m, self._last)
                self.counts[i] += 1
        self._last = m
        return m


def sensor_wrapper(faults: Sequence[SensorFault], period_s: float) -> Callable[[Sensors], FaultySensors]:
    """What `simulate(..., sensor_wrapper=...)` takes: wraps the run's sensors with `faults`."""
    return lambda sensors: FaultySensors(sensors, faults, period_s)
