"""The delay-aware MPC tracker (`[control] tracker = "mpc"`), the field's answer to a delayed
steering actuator (as Autoware's mpc_lateral_controller: a dynamic-error model, the state rolled
forward through the commands still in the actuator's pipeline, a first-order steering lag).

Each 20 Hz tick: the measured state (path errors, lateral velocity, yaw rate, measured steering
angle) is rolled through the d commands already sent and not yet acting (d = the dead time it is
told, in ticks), then a linear MPC over `[mpc] horizon_ticks` chooses the steering-wheel commands
U that minimise

    sum_j q_lateral e_y,j^2 + q_heading e_psi,j^2 + r_rate (u_j - u_j-1)^2 + r_reference (u_j - u_ss,j)^2

(u_ss: the steady-state steering for the path's curvature where u_j will act, understeer included),
subject to the actuator's rate limit on every step of the horizon. The model is linearised at this
tick's speed along the path's curvature preview (linear time-varying across ticks). The QP is small
(horizon_ticks unknowns, the command changes) and dense: its unconstrained optimum is one Cholesky
solve; where that violates the rate limit it is solved again with those bounds (scipy's bounded least
squares). The first command is sent, within the steering-wheel angle limit. With `[mpc] actuator_residual_model` a learned model of the
identified actuator model's error (simcar.learn.actuator_residual), times `[mpc] actuator_residual_gain`,
corrects the road-wheel angle at the pipeline's end before the horizon is optimised, as far as its
online guards allow (`residual_guards`: the members' spread, its recent accuracy). With `[mpc] adapt_online`
the told actuator's lag and gain and the car's cornering stiffnesses are refitted each tick from the measured
response (simcar.control.model_adaptation) and the horizon is optimised on whichever model its guards
trust. Pure NumPy/SciPy.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import lsq_linear

from simcar.config import SimConfig
from simcar.control.authority import AccuracyGuard, Authority
from simcar.control.lateral_model import (E_PSI, E_Y, MEASURED_STATE_COLUMNS, N_STATES, ActuatorModel, CarModel,
                                          LateralModel, Pipeline, dead_time_ticks)
from simcar.control.model_adaptation import ModelAdaptation
from simcar.control.tracker import PlanCommand, PreviewTracker
from simcar.errors import SimcarError
from simcar.plant.tracks import Track

def told_actuator(cfg: SimConfig) -> ActuatorModel:
    """The actuator model the MPC is told: the ideal one on the ideal actuator, else `[mpc]`'s."""
    if cfg.actuator.ideal:
        return ActuatorModel.ideal()
    m = cfg.mpc
    return ActuatorModel(dead_time_ticks(m.actuator_dead_time_s, cfg.control.control_period_s),
                         m.actuator_lag_tau_s, m.actuator_gain)


def load_residual(model_dir: str, actuator: ActuatorModel, option: str):
    """The learned actuator residual in `model_dir` as an OnlinePredictor, checked against the told actuator."""
    from simcar.learn.nn.infer import load_predictor
    residual = load_predictor(model_dir)
    if residual.horizon_ticks != actuator.dead_time_ticks or not actuator.dead_time_ticks:
        raise SimcarError(f"{option} {model_dir} predicts {residual.horizon_ticks} ticks ahead, the controller "
                          f"is told a dead time of {actuator.dead_time_ticks} ticks; train it on the same actuator.json")
    return residual


def residual_guards(residual, cfg: SimConfig, model_dir: str) -> tuple[Authority | None, AccuracyGuard | None]:
    """The residual's online guards from `[mpc]`: the spread guard (its factors times the model's validation
    spread) and the accuracy guard, through one lag; (None, None) with both off."""
    p = cfg.mpc
    period = cfg.control.control_period_s
    accuracy = None
    if p.residual_accuracy_time_constant_s > 0:
        accuracy = AccuracyGuard(residual.horizon_ticks, p.residual_accuracy_time_constant_s,
                                 p.residual_accuracy_margin, period)
    full = zero = 0.0
    if p.residual_spread_zero_factor:
        p99 = residual.artifact.metrics.get("val_spread_rad", {}).get("p99")
        if not p99:
            raise SimcarError(f"model {model_dir} records no validation spread for the residual's guard; retrain "
                              "it (simcar train LOGS --residual-of actuator.json) or set [mpc] "
                              "residual_spread_zero_factor = 0")
        full, zero = p.residual_spread_full_factor * p99, p.residual_spread_zero_factor * p99
    elif accuracy is None:
        return None, None
    return Authority(full, zero, 0.0, p.residual_authority_time_constant_s, period), accuracy


class MpcTracker:
    """Planning layer with a steering-wheel command: see the module docstring. Built like
    PreviewTracker: `MpcTracker(track, cfg)`; the speed target is PreviewTracker's."""

    name = "mpc"
    faults = None

    def __init__(self, track: Track, cfg: SimConfig, speed_override_m_s: float | None = None,
                 speed_scale: float = 1.0, actuator: ActuatorModel | None = None) -> None:
        self.track, self.cfg = track, cfg
        self.speed = PreviewTracker(track, cfg, speed_override_m_s, speed_scale)
        self.car = CarModel.from_config(cfg)
        self.actuator = actuator or told_actuator(cfg)
        self.period_s = cfg.control.control_period_s
        self.model = LateralModel(self.car, self.actuator, self.period_s)
        p = cfg.mpc
        self.n = n = int(p.horizon_ticks)
        self._weights = (math.sqrt(p.q_lateral), math.sqrt(p.q_heading), math.sqrt(p.r_rate), math.sqrt(p.r_reference))
        self._max_swa = float(cfg.vehicle.max_swa_rad)
        self._max_step = float(cfg.actuator.rate_limit_rad_s) * self.period_s
        lower = np.subtract.outer(np.arange(n), np.arange(n))          # j - i
        self._lag_index = np.where(lower >= 0, lower, 0)
        self._causal = lower >= 0
        self._cumsum = np.tril(np.ones((n, n)))                            # u = u_prev + cumsum(D)
        self._curvature = track.curvature_1_m.tolist()
        residual, guards = None, (None, None)
        if p.actuator_residual_model and not cfg.actuator.ideal:
            residual = load_residual(p.actuator_residual_model, self.actuator, "[mpc] actuator_residual_model")
            guards = residual_guards(residual, cfg, p.actuator_residual_model)
        self.pipeline = Pipeline(self.model, residual, p.actuator_residual_gain, *guards)
        self.adaptation = (ModelAdaptation(self.car, self.actuator, self.period_s, p.adaptation_memory_s,
                                           p.adaptation_margin) if p.adapt_online else None)
        self.columns = tuple(dict.fromkeys(("s", "vx", "steering_wheel_angle", "steering_wheel_angle_cmd_prev",
                                            *MEASURED_STATE_COLUMNS, *(residual.features if residual else ()))))
        self.reset()

    def reset(self) -> None:
        self.pipeline.reset()
        if self.adaptation is not None:
            self.adaptation.reset()
            self._use_models(self.adaptation.car.told, self.adaptation.actuator.told)
        self._last_cmd = 0.0
        self._started = False

    def _kappa(self, s_m: float) -> float:
        return self._curvature[self.track.index_at(s_m)] if s_m < self.track.length_m else 0.0

    def command(self, obs: Mapping[str, float]) -> PlanCommand:
        """This tick's (v_d, w_d, kappa) and steering-wheel command; obs is the tick's observation."""
        v_des = self.speed.target_speed_m_s(obs["s"], obs["vx"])
        if not self._started:   # before the first command the pipeline holds the measured angle
            self._last_cmd = obs["steering_wheel_angle"]
            self._started = True
        else:
            self._last_cmd = obs["steering_wheel_angle_cmd_prev"]
            self.pipeline.push(self._last_cmd)
            if self.adaptation is not None:
                self.adaptation.observe(obs, self._last_cmd)
                self._use_models(*self.adaptation.models())
        v = max(obs["vx"], 0.0)
        ds = v * self.period_s
        d = self.actuator.dead_time_ticks
        s0 = obs["s"]
        kappas = [self._kappa(s0 + ds * (j + 0.5)) for j in range(d + self.n)]
        model = self.model
        model.discretise(v)
        z = self.pipeline.state_after(obs, kappas[:d])
        swa = self._solve(z, kappas[d:], v)
        swa = min(max(swa, -self._max_swa), self._max_swa)
        kappa_now = kappas[d] if len(kappas) > d else 0.0
        return PlanCommand(v_des, v_des * kappa_now, kappa_now, swa)

    def fault_summary(self) -> str | None:
        return None

    def _use_models(self, car: CarModel, actuator: ActuatorModel) -> None:
        """Decide on this car and actuator model from now on (the online fits' choice of the tick)."""
        if car is not self.car or actuator is not self.actuator:
            self.car = self.model.car = car
            self.actuator = self.model.actuator = actuator
            self.model.invalidate()

    def _solve(self, z0: np.ndarray, kappas: list[float], v: float) -> float:
        """The first command of the horizon's optimum from the state z0 (after the pipeline)."""
        n, model = self.n, self.model
        ad, bd, ed = model.ad, model.bd, model.ed
        free = np.empty((n, N_STATES))      # states 1..n with U = 0
        impulse = np.empty((n, N_STATES))   # Ad^m Bd
        z, h = z0, bd
        cd = model.cd
        for j in range(n):
            z = ad @ z + ed * kappas[j]
            if cd is not None:
                z = z + cd
            free[j] = z
            impulse[j] = h
            h = ad @ h
        # state j+1 (row j) responds to u_i (i <= j) through impulse[j - i]
        g = impulse[self._lag_index] * self._causal[:, :, None]        # (n, n, N_STATES)
        wy, wpsi, wdu, wref = self._weights
        u_ss = np.array([self.car.steady_state_swa_rad(k, v) for k in kappas]) / self.actuator.gain
        # unknowns: the command changes D (u = u_prev + cumsum(D)), so that the rate limit is a box on D
        a_u = np.vstack([wy * g[:, :, E_Y], wpsi * g[:, :, E_PSI], np.zeros((n, n)), wref * np.eye(n)])
        b = np.concatenate([-wy * free[:, E_Y], -wpsi * free[:, E_PSI], np.zeros(n), wref * u_ss])
        b -= a_u @ np.full(n, self._last_cmd)
        a = a_u @ self._cumsum
        a[2 * n:3 * n] = wdu * np.eye(n)
        d = cho_solve(cho_factor(a.T @ a), a.T @ b)
        if np.max(np.abs(d)) > self._max_step:
            d = lsq_linear(a, b, bounds=(-self._max_step, self._max_step)).x
        u = self._last_cmd + np.cumsum(d)
        return float(u[0])
