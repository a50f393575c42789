"""The MPC's online model fits (simcar.control.model_adaptation): each recovers a model that differs from the
told one from the response it is shown, keeps the told model where the response does not tell them apart or
does not excite it, and stays within its bounds."""
import math

import numpy as np
from scipy.linalg import expm

from simcar.config import SimConfig
from simcar.control.lateral_model import VY, ActuatorModel, CarModel, LateralModel
from simcar.control.model_adaptation import (GAIN_RATIO_BOUNDS, STIFFNESS_RATIO_BOUNDS, ActuatorAdaptation,
                                             CarAdaptation)

PERIOD_S = 0.05
TOLD_ACTUATOR = ActuatorModel(2, 0.108, 0.979)
TOLD_CAR = CarModel.from_config(SimConfig())


def _drive_actuator(fit: ActuatorAdaptation, lag_s: float, gain: float, seconds: float, amplitude_rad: float):
    """swa(k) = a swa(k-1) + b u(k-1-d) for a square wave of commands (a step every second)."""
    a = math.exp(-PERIOD_S / lag_s)
    b = (1 - a) * gain
    d = TOLD_ACTUATOR.dead_time_ticks
    rng = np.random.default_rng(0)
    commands, swa = [0.0] * (d + 1), 0.0
    for k in range(int(seconds / PERIOD_S)):
        swa = a * swa + b * commands[-1 - d] + 0.002 * rng.standard_normal()
        fit.observe(swa, commands[-1])
        commands.append(amplitude_rad * (1 if (k // 20) % 2 else -1))
    return fit.model()


def test_the_actuator_fit_finds_a_slower_weaker_actuator():
    model = _drive_actuator(ActuatorAdaptation(TOLD_ACTUATOR, PERIOD_S, 10.0, 0.1), 0.2, 0.9, 30.0, 0.5)
    assert model is not TOLD_ACTUATOR
    assert abs(model.lag_tau_s - 0.2) < 0.02 and abs(model.gain - 0.9) < 0.02
    assert model.dead_time_ticks == TOLD_ACTUATOR.dead_time_ticks


def test_the_actuator_fit_keeps_the_told_model_without_excitation_and_within_bounds():
    fit = ActuatorAdaptation(TOLD_ACTUATOR, PERIOD_S, 10.0, 0.1)
    assert _drive_actuator(fit, 0.2, 0.9, 30.0, 0.001) is TOLD_ACTUATOR   # commands within the noise
    strong = _drive_actuator(ActuatorAdaptation(TOLD_ACTUATOR, PERIOD_S, 10.0, 0.1), 0.2, 3.0, 30.0, 0.5)
    assert strong.gain <= GAIN_RATIO_BOUNDS[1] * TOLD_ACTUATOR.gain + 1e-12


def _drive_car(stiffness_ratio: float, lateral_bias_m_s2: float, seconds: float = 30.0,
               amplitude_rad: float = 0.03) -> CarAdaptation:
    """A linear single-track car of `stiffness_ratio` times the told stiffnesses, pushed sideways by a constant
    acceleration, steered in a 0.3 Hz sine at 15 m/s; the fit reads its observations each tick."""
    c, v = TOLD_CAR, 15.0
    cf, cr = stiffness_ratio * c.cf_n_rad, stiffness_ratio * c.cr_n_rad
    a = np.zeros((4, 4))   # [vy, r | delta, 1]
    a[0, :] = [-(cf + cr) / (c.mass_kg * v), (cr * c.lr_m - cf * c.lf_m) / (c.mass_kg * v) - v, cf / c.mass_kg,
               lateral_bias_m_s2]
    a[1, :] = [(cr * c.lr_m - cf * c.lf_m) / (c.yaw_inertia_kg_m2 * v),
               -(cf * c.lf_m ** 2 + cr * c.lr_m ** 2) / (c.yaw_inertia_kg_m2 * v), cf * c.lf_m / c.yaw_inertia_kg_m2, 0]
    fine = 0.005
    phi = expm(a * fine)
    fit = CarAdaptation(c, PERIOD_S, 10.0, 0.1)
    x = np.zeros(4)
    x[3] = 1.0
    for k in range(int(seconds / PERIOD_S)):
        t = k * PERIOD_S
        for j in range(int(PERIOD_S / fine)):
            x[2] = amplitude_rad * math.sin(2 * math.pi * 0.3 * (t + j * fine))
            x = phi @ x
        obs = {"vx": v, "vy": x[0] - c.lr_m * x[1], "wz": x[1], "steering_wheel_angle": x[2] * c.steering_ratio,
               "lateral_error": 0.0, "heading_error": 0.0}
        fit.observe(obs)
    return fit


def test_the_car_fit_finds_softer_tyres_and_a_side_force():
    fit = _drive_car(0.8, 0.3)
    model = fit.model()
    assert abs(model.cf_n_rad / TOLD_CAR.cf_n_rad - 0.8) < 0.05
    assert abs(model.cr_n_rad / TOLD_CAR.cr_n_rad - 0.8) < 0.05
    assert abs(model.lateral_bias_m_s2 - 0.3) < 0.05


def test_the_car_fit_keeps_the_told_car_when_the_car_is_the_told_one():
    assert _drive_car(1.0, 0.0).model() is TOLD_CAR


def test_the_car_fit_stays_within_its_bounds():
    model = _drive_car(0.3, 0.0).model()
    assert model.cf_n_rad >= STIFFNESS_RATIO_BOUNDS[0] * TOLD_CAR.cf_n_rad - 1e-6


def test_a_side_force_in_the_car_model_moves_the_predicted_state():
    biased = CarModel(**{**TOLD_CAR.__dict__, "lateral_bias_m_s2": 0.3})
    plain, pushed = LateralModel(TOLD_CAR, TOLD_ACTUATOR, PERIOD_S), LateralModel(biased, TOLD_ACTUATOR, PERIOD_S)
    plain.discretise(10.0)
    pushed.discretise(10.0)
    z = np.zeros(5)
    assert plain.cd is None and not plain.step(z, 0.0, 0.0).any()
    assert abs(pushed.step(z, 0.0, 0.0)[VY] - 0.3 * PERIOD_S) < 0.005


def test_the_prediction_correction_learns_a_predictor_that_overshoots_and_stays_off_on_noise():
    """The learned predictor's online correction (simcar.control.adaptation): predictions twice the outcome
    give a gain near 0.5 once excited; predictions within the noise never switch it on."""
    from simcar.control.adaptation import PredictionCorrection
    rng = np.random.default_rng(0)
    fit = PredictionCorrection(PERIOD_S)
    for k in range(600):
        e = 0.2 * math.sin(2 * math.pi * 0.2 * k * PERIOD_S)
        fit.update(2.0 * e, e + 0.002 * rng.standard_normal())
    assert fit.active and abs(fit.gain - 0.5) < 0.02 and abs(fit.apply(0.1) - 0.05) < 0.005
    quiet = PredictionCorrection(PERIOD_S)
    for _ in range(600):
        quiet.update(0.001 * rng.standard_normal(), 0.001 * rng.standard_normal())
    assert not quiet.active and quiet.apply(0.1) == 0.1
