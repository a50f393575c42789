"""The paper's eq. (5) feedforward stage: predicted error in, compensation out.

Pure Python, no PyBullet or torch. With T the control period and ê the
predicted error ê(t + tau) (rad at the steering wheel):

- |desired yaw rate| < threshold (straight road): PI, kp·ê + ki·Tz/(z-1)·ê,
  i.e. kp·ê_k + ki·T·(ê_0 + ... + ê_k); the integral term restarts (at the
  current sample) whenever ê changes sign, and is clamped to the authority.
- otherwise (curve): PD, kp·ê + kd·(z-1)/(Tz)·ê = kp·ê_k + kd·(ê_k - ê_{k-1})/T.

Bumpless transfer: the last accepted ê is kept in both modes, so the first PD
tick differentiates a real difference (no derivative kick), and a new PI phase
starts with a fresh integrator. At a switch, the difference between the last
output and the new law's output is carried as an offset that decays with
`transfer_time_constant_s`, so the output is continuous at the switch and
glides onto the new law. The result always passes through the authority: a
rate limit |Δu| <= max_compensation_rate_rad_s·T, then |u| <= max_compensation_rad.

Guard: a NaN, inf or |ê| > max_abs_prediction_rad (or a non-finite desired
yaw rate) gives exactly zero for that tick, counts a fault and resets the
dynamic state; the next tick restarts from zero through the rate limit.
"""
from __future__ import annotations

import math

from simcar.config import CompensatorParams
from simcar.errors import SimcarError


def limit_authority(previous_rad: float, target_rad: float, max_step_rad: float, max_abs_rad: float) -> float:
    """`target_rad` moved to from `previous_rad` by at most `max_step_rad`, then clamped to ±`max_abs_rad`."""
    step = min(max(target_rad - previous_rad, -max_step_rad), max_step_rad)
    return min(max(previous_rad + step, -max_abs_rad), max_abs_rad)


class FeedforwardCompensator:
    """Eq. (5): PI on straight road, PD in curves, bumpless, bounded, guarded.

    Parameters
    ----------
    params : CompensatorParams
        Gains, yaw-rate threshold, authority and guard limits.
    control_period_s : float
        Sample period T (s).

    Attributes
    ----------
    faults : int
        Ticks whose input was rejected since the last `reset`.
    mode : str
        Law of the last tick: "pi", "pd" or "fault" ("pi" before the first tick).
    """

    def __init__(self, params: CompensatorParams, control_period_s: float):
        if not control_period_s > 0 or not math.isfinite(control_period_s):
            raise SimcarError(f"control period must be finite and > 0, got {control_period_s!r}")
        if params.transfer_time_constant_s < 0:
            raise SimcarError(f"config [compensator] transfer_time_constant_s = {params.transfer_time_constant_s} "
                              "is impossible; it must be >= 0")
        self.params = params
        self._period_s = float(control_period_s)
        self._kp = float(params.kp)
        self._ki_t = float(params.ki) * self._period_s
        self._kd_over_t = float(params.kd) / self._period_s
        self._threshold_rad_s = float(params.yaw_rate_threshold_rad_s)
        self._max_rad = float(params.max_compensation_rad)
        self._max_step_rad = float(params.max_compensation_rate_rad_s) * self._period_s
        self._max_prediction_rad = float(params.max_abs_prediction_rad)
        tau_s = float(params.transfer_time_constant_s)
        self._offset_keep = math.exp(-self._period_s / tau_s) if tau_s > 0 else 0.0
        self.reset()

    def reset(self) -> None:
        """Start over: zero output and state, `faults` = 0, mode "pi"."""
        self.faults = 0
        self.mode = "pi"
        self.restart()

    def restart(self) -> None:
        """Zero output and dynamic state, as after a fault; `faults` is kept."""
        self._law: str | None = None  # law of the previous accepted tick; None: no history
        self._integral_rad = 0.0
        self._prev_error_rad = 0.0
        self._last_sign = 0.0
        self._offset_rad = 0.0
        self._out_rad = 0.0

    def step(self, predicted_error_rad: float, yaw_rate_des_rad_s: float) -> float:
        """Compensation u1 for this tick (rad at the steering wheel), to add to the nominal command.

        Parameters
        ----------
        predicted_error_rad : float
            Predicted steering error ê(t + tau) (rad).
        yaw_rate_des_rad_s : float
            Desired yaw rate of the planning layer (rad/s); selects PI or PD.
        """
        e = float(predicted_error_rad)
        yaw_rate = float(yaw_rate_des_rad_s)
        if not (math.isfinite(e) and abs(e) <= self._max_prediction_rad and math.isfinite(yaw_rate)):
            self.faults += 1
            self.mode = "fault"
            self.restart()
            return 0.0

        law = "pi" if abs(yaw_rate) < self._threshold_rad_s else "pd"
        fresh = self._law is None
        if fresh:
            self._prev_error_rad = e
        sign = 1.0 if e > 0 else (-1.0 if e < 0 else 0.0)
        if law == "pi":
            if law != self._law or sign * self._last_sign < 0:
                self._integral_rad = 0.0
            self._integral_rad += self._ki_t * e
            self._integral_rad = min(max(self._integral_rad, -self._max_rad), self._max_rad)
            raw = self._kp * e + self._integral_rad
        else:
            raw = self._kp * e + self._kd_over_t * (e - self._prev_error_rad)
        if fresh:
            self._offset_rad = 0.0
        elif law != self._law:
            self._offset_rad = self._out_rad - raw
        else:
            self._offset_rad *= self._offset_keep

        out = limit_authority(self._out_rad, raw + self._offset_rad, self._max_step_rad, self._max_rad)

        self._law = law
        self.mode = law
        self._prev_error_rad = e
        if sign:
            self._last_sign = sign
        self._out_rad = out
        return out
