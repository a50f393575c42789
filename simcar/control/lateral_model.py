"""The controllers' model of the car: a linear dynamic bicycle in path-error coordinates, behind a
linear steering actuator (whole-tick dead time, first-order lag, gain). Pure NumPy/SciPy.

State z = [e_y, e_psi, vy, r, delta]: lateral error of the rear-axle centre (m, + left of the
path), heading error (rad), lateral velocity of the centre of mass (m/s, body frame), yaw rate
(rad/s) and road-wheel angle (rad). Inputs: the steering-wheel command u (rad) and the path
curvature kappa (1/m) under the car. Linear tyres Fy = C alpha on each axle (Rajamani, Vehicle
Dynamics and Control, 2nd ed., eq. 2.31 and sec. 3.2, with the error written at the rear axle):

    e_y'   = vy - lr r + v e_psi             e_psi' = r - v kappa
    vy'    = -(Cf + Cr)/(m v) vy + ((Cr lr - Cf lf)/(m v) - v) r + Cf/m delta
    r'     = (Cr lr - Cf lf)/(Iz v) vy - (Cf lf^2 + Cr lr^2)/(Iz v) r + Cf lf/Iz delta
    (plus the car model's constant lateral and yaw accelerations, zero unless an online fit found some)
    delta' = (gain u / ratio - delta) / lag_tau

Timing, against the ideal actuator: the command of tick k drives the wheels over [k, k + 1) on
the ideal actuator and over [k + d, k + d + 1) behind a dead time of d ticks, so the measured
angle at tick k + 1 + d is the first to show it (`simcar identify` fits d this way). Each period
is discretised exactly (zero-order hold, matrix exponential `expm_small`) at the speed of the tick.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from simcar.config import SimConfig
from simcar.matrix_exp import expm_small

N_STATES = 5
E_Y, E_PSI, VY, R, DELTA = range(N_STATES)
MIN_MODEL_SPEED_M_S = 1.0
"""The tyre terms divide by the speed; below this the model is evaluated at this speed."""
MIN_LAG_S = 1e-3
"""A lag of zero is modelled as this (the road wheels then follow the command within the period)."""
MAX_RESIDUAL_RAD = 0.3
"""A learned actuator residual is trusted up to this (steering-wheel rad); beyond, it is clipped."""


@dataclass(frozen=True)
class ActuatorModel:
    """A linear model of the steering actuator, as `simcar identify` fits it (steering-wheel rad in
    and out): the command acts `dead_time_ticks` control periods late, through a first-order lag of
    `lag_tau_s` and a static `gain`."""

    dead_time_ticks: int = 0
    lag_tau_s: float = 0.0
    gain: float = 1.0

    @classmethod
    def ideal(cls) -> "ActuatorModel":
        return cls()


@dataclass(frozen=True)
class CarModel:
    """The car as the controllers' models see it (SI units, axle cornering stiffnesses)."""

    mass_kg: float
    yaw_inertia_kg_m2: float
    lf_m: float
    lr_m: float
    cf_n_rad: float
    cr_n_rad: float
    steering_ratio: float
    lateral_bias_m_s2: float = 0.0
    yaw_bias_rad_s2: float = 0.0
    """A constant lateral acceleration and yaw acceleration besides the tyres' (a side wind, a crossfall): zero
    in every identified model; the online fit (simcar.control.model_adaptation) estimates them."""

    @classmethod
    def from_config(cls, cfg: SimConfig) -> "CarModel":
        """The car the controllers were told: `[mpc]`'s identified model (mass, inertia, centre of mass,
        axle stiffnesses) on the spec sheet's wheelbase and steering ratio; never the plant's tyres."""
        v, m = cfg.vehicle, cfg.mpc
        return cls(m.model_mass_kg, m.yaw_inertia_kg_m2, v.wheelbase_m - m.cg_to_rear_axle_m, m.cg_to_rear_axle_m,
                   m.model_cornering_stiffness_front_n_rad, m.model_cornering_stiffness_rear_n_rad, v.steering_ratio)

    @property
    def wheelbase_m(self) -> float:
        return self.lf_m + self.lr_m

    @property
    def understeer_gradient_rad_s2_m(self) -> float:
        """K_us: road-wheel angle beyond L kappa per m/s^2 of lateral acceleration (rad s^2/m)."""
        return self.mass_kg / self.wheelbase_m * (self.lr_m / self.cf_n_rad - self.lf_m / self.cr_n_rad)

    def steady_state_swa_rad(self, curvature_1_m: float, speed_m_s: float) -> float:
        """Steering-wheel angle that holds `curvature_1_m` at `speed_m_s`: ratio (L kappa + K_us v^2 kappa)."""
        return self.steering_ratio * curvature_1_m * (self.wheelbase_m + self.understeer_gradient_rad_s2_m
                                                      * speed_m_s * speed_m_s)


class LateralModel:
    """Discrete (period_s) path-error model of `car` behind `actuator`; `discretise(v)` once per tick."""

    def __init__(self, car: CarModel, actuator: ActuatorModel, period_s: float) -> None:
        self.car, self.actuator, self.period_s = car, actuator, period_s
        self.ad = np.eye(N_STATES)
        self.bd = np.zeros(N_STATES)
        self.ed = np.zeros(N_STATES)
        self.cd: np.ndarray | None = None
        """The constant accelerations' effect over one period (None: the car model has none)."""
        self._speed: float | None = None

    def invalidate(self) -> None:
        """The car or actuator changed: the next `discretise` recomputes."""
        self._speed = None

    def discretise(self, speed_m_s: float) -> None:
        """Ad, Bd (per rad of steering-wheel command), Ed (per 1/m of curvature) at this speed."""
        v = max(speed_m_s, MIN_MODEL_SPEED_M_S)
        if v == self._speed:
            return
        c = self.car
        cf, cr, lf, lr, m, iz = c.cf_n_rad, c.cr_n_rad, c.lf_m, c.lr_m, c.mass_kg, c.yaw_inertia_kg_m2
        tau = max(self.actuator.lag_tau_s, MIN_LAG_S)
        a = np.zeros((N_STATES + 2, N_STATES + 2))
        a[E_Y, VY], a[E_Y, R], a[E_Y, E_PSI] = 1.0, -lr, v
        a[E_PSI, R] = 1.0
        a[VY, VY], a[VY, R], a[VY, DELTA] = -(cf + cr) / (m * v), (cr * lr - cf * lf) / (m * v) - v, cf / m
        a[R, VY], a[R, R], a[R, DELTA] = (cr * lr - cf * lf) / (iz * v), -(cf * lf * lf + cr * lr * lr) / (iz * v), cf * lf / iz
        a[DELTA, DELTA] = -1.0 / tau
        a[DELTA, N_STATES] = self.actuator.gain / (c.steering_ratio * tau)   # input u (steering-wheel rad)
        a[E_PSI, N_STATES + 1] = -v                                        # input kappa
        biased = bool(c.lateral_bias_m_s2 or c.yaw_bias_rad_s2)
        if biased:   # a third input, held at 1: the constant accelerations
            a = np.pad(a, ((0, 1), (0, 1)))
            a[VY, N_STATES + 2], a[R, N_STATES + 2] = c.lateral_bias_m_s2, c.yaw_bias_rad_s2
        phi = expm_small(a * self.period_s)
        self.ad = phi[:N_STATES, :N_STATES]
        self.bd = phi[:N_STATES, N_STATES].copy()
        self.ed = phi[:N_STATES, N_STATES + 1].copy()
        self.cd = phi[:N_STATES, N_STATES + 2].copy() if biased else None
        self._speed = v

    def step(self, z: np.ndarray, u_swa_rad: float, curvature_1_m: float) -> np.ndarray:
        """The state one period on, the command u acting (after any dead time) and the path curvature kappa."""
        z = self.ad @ z + self.bd * u_swa_rad + self.ed * curvature_1_m
        return z if self.cd is None else z + self.cd


MEASURED_STATE_COLUMNS = ("lateral_error", "heading_error", "vy", "wz", "steering_wheel_angle")
"""The observation's columns `measured_state` reads."""


def measured_state(row, car: CarModel) -> np.ndarray:
    """z from a tick's observation: the log row's rear-axle errors, vy (rear axle) moved to the centre
    of mass, yaw rate and the measured steering-wheel angle as the road-wheel angle."""
    r = row["wz"]
    return np.array([row["lateral_error"], row["heading_error"], row["vy"] + car.lr_m * r, r,
                     row["steering_wheel_angle"] / car.steering_ratio])


def roll_through_pipeline(model: LateralModel, z: np.ndarray, pending_swa_rad, curvatures_1_m) -> np.ndarray:
    """The state after the commands still in the dead time's pipeline (oldest first) have acted."""
    for u, kappa in zip(pending_swa_rad, curvatures_1_m):
        z = model.step(z, u, kappa)
    return z


class Pipeline:
    """The steering-wheel commands sent and not yet acting behind the told dead time (d ticks, oldest
    first), and the car's state once they have acted: what the model-based compensator and the MPC
    decide on.

    Timing: at tick k the pipeline holds the commands of ticks k - d .. k - 1 (`push` each one as it is
    sent); before d have been sent the missing ones are the measured angle (the wheels hold it). With a
    learned `residual` (an OnlinePredictor of the told model's error d ticks ahead,
    simcar.learn.actuator_residual), stepped every tick on the observation, `residual_gain` times its
    prediction (clipped to MAX_RESIDUAL_RAD), times the `authority` guard's factor of the tick
    (simcar.control.authority; None: 1), is taken off the rolled-forward road-wheel angle. An
    `accuracy` guard (simcar.control.authority.AccuracyGuard, with `authority`) scores the residual
    on the steering-wheel angle measured d ticks after each prediction and lets it act only while
    it beats the linear model there."""

    def __init__(self, model: LateralModel, residual=None, residual_gain: float = 1.0, authority=None,
                 accuracy=None) -> None:
        if accuracy is not None and authority is None:
            raise ValueError("an accuracy guard acts through an authority (its lag): pass both")
        self.model, self.residual, self.residual_gain = model, residual, float(residual_gain)
        self.authority, self.accuracy = authority, accuracy
        self.dead_time_ticks = d = model.actuator.dead_time_ticks
        if residual is not None and (residual.horizon_ticks != d or not d):
            raise ValueError(f"an actuator residual predicting {residual.horizon_ticks} ticks ahead needs a told "
                             f"dead time of as many ticks (told {d})")
        self._sent: deque[float] = deque(maxlen=max(d, 1))

    def reset(self) -> None:
        self._sent.clear()
        if self.residual is not None:
            self.residual.reset()
        if self.authority is not None:
            self.authority.reset()
        if self.accuracy is not None:
            self.accuracy.reset()

    def push(self, swa_cmd_rad: float) -> None:
        """Record the command sent this tick (it acts d ticks from now)."""
        if self.dead_time_ticks:
            self._sent.append(swa_cmd_rad)

    def pending(self, measured_swa_rad: float) -> list[float]:
        """The d commands not yet acting, oldest first (steering-wheel rad): the measured angle for those not sent."""
        return [measured_swa_rad] * (self.dead_time_ticks - len(self._sent)) + list(self._sent)

    def state_after(self, obs: Mapping[str, float], curvatures_1_m: Sequence[float]) -> np.ndarray:
        """z once the pending commands have acted, from this tick's observation; `curvatures_1_m`: the
        path's curvature under the car over each of the d ticks (the model is discretised already)."""
        d, car = self.dead_time_ticks, self.model.car
        if not d:
            return measured_state(obs, car)
        pending = self.pending(obs["steering_wheel_angle"])
        z = measured_state(obs, car)
        e_lin = self.residual.step(obs) if self.residual is not None else math.nan
        accuracy = self.accuracy
        if accuracy is not None:
            accuracy.observe(obs["steering_wheel_angle"])
        if not math.isfinite(e_lin):
            z = roll_through_pipeline(self.model, z, pending, curvatures_1_m)
            if accuracy is not None:
                accuracy.record(z[DELTA] * car.steering_ratio, e_lin)
            return z
        # the learned error of the linear model at the pipeline's end, taken off the road-wheel angle in d
        # equal parts along the rollout (the error builds up from none at the measurement), the remainder
        # that the lag let decay added at the end: the rolled-forward angle is corrected by all of it
        factor = 1.0
        if self.authority is not None:
            factor = self.authority.update(self.residual, accuracy.target() if accuracy is not None else 1.0)
        e_clipped = min(max(e_lin, -MAX_RESIDUAL_RAD), MAX_RESIDUAL_RAD)
        correction = self.residual_gain * factor * e_clipped / car.steering_ratio
        part, applied, decay = correction / d, 0.0, float(self.model.ad[DELTA, DELTA])
        for u, kappa in zip(pending, curvatures_1_m):
            z = self.model.step(z, u, kappa)
            z[DELTA] -= part
            applied = decay * applied + part
        z[DELTA] -= correction - applied
        if accuracy is not None:   # the linear model's own prediction: the corrected angle plus the correction
            accuracy.record((z[DELTA] + correction) * car.steering_ratio, e_clipped)
        return z


def dead_time_ticks(cfg_dead_time_s: float, period_s: float) -> int:
    """A dead time in whole control ticks (rounded)."""
    return int(round(cfg_dead_time_s / period_s)) if math.isfinite(cfg_dead_time_s) else 0
