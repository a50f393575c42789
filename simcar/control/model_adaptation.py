"""Online adaptation of the MPC's told models (`[mpc] adapt_online`): while the car drives, the actuator
model (first-order lag and gain) and the car model (the two axle cornering stiffnesses) are refitted by
recursive least squares with exponential forgetting from the measured response, for the car being driven
rather than the one that was identified.

Every control tick (20 Hz), from the observation only (measured signals, the commands sent):

- actuator: swa(k) = a swa(k-1) + b u(k-1-d), the measured steering-wheel angle against the command that
  acted over the last period (d: the told dead time in ticks). a = exp(-T/lag), b = (1 - a) gain: the ZOH
  discretisation of the told model (simcar.control.lateral_model), so (a, b) map back to (lag, gain);
- car: the dynamic bicycle's two force balances, vy' + vx r = (Cf alpha_f + Cr alpha_r) / m + b_y and
  r' = (lf Cf alpha_f - lr Cr alpha_r) / Iz + b_r, with vy' and r' as central differences over two ticks
  and the slip angles from the measured vy (moved to the centre of mass), r and road-wheel angle, on the
  told mass, inertia and geometry. (Cf, Cr), as ratios to the told stiffnesses, by RLS; the constant
  accelerations (b_y, b_r) that no tyre explains (a side wind, a crossfall) as running means of what the
  tyres leave, over the same memory: the MPC then plans against them (offset-free).

Guards, per model, as simcar.control.adaptation's: an update of the actuator's (a, b) and the car's
stiffnesses only while the regressor's running mean square (the same memory) shows excitation (a demanded
change of the steering angle; lateral acceleration at speed), each parameter within bounds, and the fit
is used only while its running mean-square error on
the pairs it had not yet seen is below (1 - margin) times the told model's on the same pairs; otherwise the
told model stands. Pure NumPy.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from simcar.control.adaptation import ForgettingLeastSquares
from simcar.control.lateral_model import MIN_LAG_S, ActuatorModel, CarModel, measured_state, R, VY, DELTA

MIN_EXCITATION_SWA_RAD = 0.02
"""The actuator fit updates only while the demanded change of angle's running RMS is above this (rad)."""
MIN_EXCITATION_LATERAL_M_S2 = 0.4
"""The car fit updates only while the lateral acceleration's running RMS is above this (m/s^2)..."""
MIN_SPEED_M_S = 5.0
"""... and the car is faster than this."""
LAG_BOUNDS_S = (0.02, 0.5)
GAIN_RATIO_BOUNDS = (0.7, 1.3)
"""The adapted lag (s), and gain as a ratio of the told gain, stay within these."""
STIFFNESS_RATIO_BOUNDS = (0.6, 1.5)
"""The adapted axle cornering stiffnesses, as ratios of the told ones, stay within these."""
MAX_LATERAL_BIAS_M_S2 = 1.0
MAX_YAW_BIAS_RAD_S2 = 1.0
"""The constant accelerations the car fit may find stay within these (a 15 m/s crosswind is about 0.3 m/s^2)."""
MIN_SCORED_TICKS = 20
"""A fit is not used before it has been scored on this many ticks (1 s)."""


class _Scored:
    """The running mean-square errors of the fit and of the told model on pairs not yet seen, and the
    regressor's running excitation, all over one memory."""

    def __init__(self, forget: float, margin: float) -> None:
        self.forget, self.margin = forget, margin
        self.reset()

    def reset(self) -> None:
        self.ms_fit = self.ms_told = self.excitation = 0.0

    def score(self, fit_error: float, told_error: float, excitation: float) -> None:
        lam = self.forget
        self.ms_fit = lam * self.ms_fit + (1.0 - lam) * fit_error
        self.ms_told = lam * self.ms_told + (1.0 - lam) * told_error
        self.excitation = lam * self.excitation + (1.0 - lam) * excitation

    def better(self) -> bool:
        """The fit's running error is below (1 - margin) times the told model's."""
        return self.ms_fit < (1.0 - self.margin) * self.ms_told

    def trusted(self, min_excitation: float, updates: int) -> bool:
        """better(), once updated and while the regressor is excited."""
        return updates > 0 and self.better() and self.excitation >= min_excitation


class ActuatorAdaptation:
    """The told actuator's lag and gain refitted online (module docstring); `model()` is the one to use."""

    def __init__(self, told: ActuatorModel, period_s: float, memory_s: float, margin: float) -> None:
        self.told, self.period_s = told, period_s
        forget = math.exp(-period_s / memory_s)
        a0 = math.exp(-period_s / max(told.lag_tau_s, MIN_LAG_S))
        a_lo, a_hi = (math.exp(-period_s / lag) for lag in LAG_BOUNDS_S)
        b0 = (1.0 - a0) * told.gain
        self.rls = ForgettingLeastSquares(np.array([a0, b0]), forget, np.array([a_lo, 0.0]),
                                          np.array([a_hi, 2.0 * b0 + 1e-9]), prior_variance=1.0)
        self.scored = _Scored(forget, margin)
        self._sent: deque[float] = deque(maxlen=told.dead_time_ticks + 1)
        self._last_swa: float | None = None

    def reset(self) -> None:
        self.rls.reset()
        self.scored.reset()
        self._sent.clear()
        self._last_swa = None

    def observe(self, swa_rad: float, last_cmd_rad: float) -> None:
        """This tick's measured angle and the command sent last tick."""
        self._sent.append(last_cmd_rad)
        prev, self._last_swa = self._last_swa, swa_rad
        if prev is None or len(self._sent) < self._sent.maxlen or not math.isfinite(swa_rad):
            return
        phi = np.array([prev, self._sent[0]])
        error = swa_rad - float(phi @ self.rls.theta)
        told_error = swa_rad - float(phi @ self.rls.theta0)
        self.scored.score(error * error, told_error * told_error, (self._sent[0] - prev) ** 2)
        if self.scored.excitation >= MIN_EXCITATION_SWA_RAD ** 2:
            self.rls.update(phi, error)

    def model(self) -> ActuatorModel:
        if not self.scored.trusted(MIN_EXCITATION_SWA_RAD ** 2, self.rls.updates):
            return self.told
        a, b = (float(x) for x in self.rls.theta)
        lo, hi = GAIN_RATIO_BOUNDS
        gain = min(max(b / (1.0 - a), lo * self.told.gain), hi * self.told.gain)
        return ActuatorModel(self.told.dead_time_ticks, -self.period_s / math.log(a), gain)


class CarAdaptation:
    """The told car's axle cornering stiffnesses refitted online (module docstring); `model()` is the one
    to use."""

    def __init__(self, told: CarModel, period_s: float, memory_s: float, margin: float) -> None:
        self.told, self.period_s = told, period_s
        forget = math.exp(-period_s / memory_s)
        lo, hi = STIFFNESS_RATIO_BOUNDS
        self.forget = forget
        self.rls = ForgettingLeastSquares(np.ones(2), forget, np.full(2, lo), np.full(2, hi), prior_variance=0.1)
        self.scored = _Scored(forget, margin)
        self._rows: deque[tuple[float, float, float, float]] = deque(maxlen=3)
        self._bias_bound = np.array([MAX_LATERAL_BIAS_M_S2, MAX_YAW_BIAS_RAD_S2])
        self.reset()

    def reset(self) -> None:
        self.rls.reset()
        self.scored.reset()
        self._rows.clear()
        self.bias = np.zeros(2)
        self.ticks = 0

    def observe(self, obs: Mapping[str, float]) -> None:
        """This tick's observation (vx, vy, wz, steering_wheel_angle and the path errors)."""
        z = measured_state(obs, self.told)
        self._rows.append((float(obs["vx"]), float(z[VY]), float(z[R]), float(z[DELTA])))
        if len(self._rows) < 3:
            return
        (_, vy0, r0, _), (v, vy, r, delta), (_, vy2, r2, _) = self._rows
        if not all(math.isfinite(x) for row in self._rows for x in row) or v < MIN_SPEED_M_S:
            return
        c = self.told
        dt2 = 2.0 * self.period_s
        alpha_f = delta - (vy + c.lf_m * r) / v
        alpha_r = -(vy - c.lr_m * r) / v
        equations = ((np.array([c.cf_n_rad * alpha_f, c.cr_n_rad * alpha_r]) / c.mass_kg,
                      (vy2 - vy0) / dt2 + v * r),
                     (np.array([c.lf_m * c.cf_n_rad * alpha_f, -c.lr_m * c.cr_n_rad * alpha_r]) / c.yaw_inertia_kg_m2,
                      (r2 - r0) / dt2))
        errors = np.array([y - float(phi @ self.rls.theta) for phi, y in equations]) - self.bias
        told = [y - float(phi @ self.rls.theta0) for phi, y in equations]
        self.scored.score(float(errors @ errors), sum(e * e for e in told), (v * r) ** 2)
        self.ticks += 1
        self.bias = np.clip(self.bias + (1.0 - self.forget) * errors, -self._bias_bound, self._bias_bound)
        if self.scored.excitation >= MIN_EXCITATION_LATERAL_M_S2 ** 2:
            for i, (phi, y) in enumerate(equations):   # forgetting once per tick
                self.rls.update(phi, y - self.bias[i] - float(phi @ self.rls.theta), None if i == 0 else 1.0)

    def model(self) -> CarModel:
        if self.ticks < MIN_SCORED_TICKS or not self.scored.better():
            return self.told
        front, rear = (float(x) for x in self.rls.theta)
        return replace(self.told, cf_n_rad=front * self.told.cf_n_rad, cr_n_rad=rear * self.told.cr_n_rad,
                       lateral_bias_m_s2=float(self.bias[0]), yaw_bias_rad_s2=float(self.bias[1]))


class ModelAdaptation:
    """Both fits behind one call a tick: `observe(obs, last_cmd)` then `models()` -> (car, actuator)."""

    def __init__(self, car: CarModel, actuator: ActuatorModel, period_s: float, memory_s: float,
                 margin: float) -> None:
        self.car = CarAdaptation(car, period_s, memory_s, margin)
        self.actuator = ActuatorAdaptation(actuator, period_s, memory_s, margin)

    def reset(self) -> None:
        self.car.reset()
        self.actuator.reset()

    def observe(self, obs: Mapping[str, float], last_cmd_rad: float) -> None:
        self.car.observe(obs)
        self.actuator.observe(float(obs["steering_wheel_angle"]), last_cmd_rad)

    def models(self) -> tuple[CarModel, ActuatorModel]:
        return self.car.model(), self.actuator.model()
