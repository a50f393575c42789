"""Drive-by-wire layer at 20 Hz, pure Python.

- Dataspeed YawControl: nominal steering-wheel angle `swa = ratio * atan(L * w_d / v)`,
  `v` the measured speed, or the commanded one while the measured is below
  0.5 m/s; optional yaw-rate feedback; clamp.
- A speed PI giving throttle and brake.
"""
from __future__ import annotations

import math

from simcar.config import ControlParams, VehicleParams


class DbwSteering:
    """Dataspeed-style yaw control: nominal steering-wheel angle from the commanded yaw rate."""

    def __init__(self, vehicle: VehicleParams, control: ControlParams) -> None:
        self.vehicle = vehicle
        self.control = control

    def nominal_swa_rad(self, yaw_rate_des_rad_s: float, v_des_m_s: float, speed_m_s: float,
                        yaw_rate_rad_s: float) -> float:
        v = speed_m_s if speed_m_s >= self.control.min_speed_for_yaw_m_s else v_des_m_s
        v = max(v, 0.1)
        swa = self.vehicle.steering_ratio * math.atan(self.vehicle.wheelbase_m * yaw_rate_des_rad_s / v)
        swa += self.control.yaw_rate_feedback_gain * (yaw_rate_des_rad_s - yaw_rate_rad_s)
        return clamp(swa, self.vehicle.max_swa_rad)


class SpeedController:
    """PI on speed error, anti-windup by clamping; positive output is throttle, negative brake."""

    def __init__(self, params: ControlParams) -> None:
        self.params = params
        self.integral_m = 0.0

    def reset(self) -> None:
        self.integral_m = 0.0

    def step(self, v_des_m_s: float, speed_m_s: float, period_s: float) -> tuple[float, float]:
        err = v_des_m_s - speed_m_s
        self.integral_m = clamp(self.integral_m + err * period_s, 0.6 / max(self.params.speed_ki, 1e-9))
        u = self.params.speed_kp * err + self.params.speed_ki * self.integral_m
        if u >= 0.0:
            return min(u, 1.0), 0.0
        return 0.0, min(-u, 1.0)


def clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))
