"""The delay-aware MPC tracker and the controllers' lateral model."""
import math

import numpy as np
import pytest

from simcar.config import SimConfig
from simcar.control.lateral_model import ActuatorModel, CarModel, LateralModel
from simcar.control.mpc import MpcTracker, told_actuator
from simcar.plant.tracks import load_track
from simcar.sim import simulate


def test_the_model_holds_a_circle_at_its_steady_state_steering():
    """Steering the steady-state angle of the curvature, the model's errors stay at zero."""
    cfg = SimConfig()
    car = CarModel.from_config(cfg)
    model = LateralModel(car, ActuatorModel(), 0.05)
    v, kappa = 10.0, 0.02
    model.discretise(v)
    swa = car.steady_state_swa_rad(kappa, v)
    # start in the steady state: delta, yaw rate and lateral velocity of the circle
    delta = swa / car.steering_ratio
    r = v * kappa
    a = np.array([[-(car.cf_n_rad + car.cr_n_rad) / (car.mass_kg * v),
                   (car.cr_n_rad * car.lr_m - car.cf_n_rad * car.lf_m) / (car.mass_kg * v) - v],
                  [(car.cr_n_rad * car.lr_m - car.cf_n_rad * car.lf_m) / (car.yaw_inertia_kg_m2 * v),
                   -(car.cf_n_rad * car.lf_m ** 2 + car.cr_n_rad * car.lr_m ** 2) / (car.yaw_inertia_kg_m2 * v)]])
    b = np.array([car.cf_n_rad / car.mass_kg, car.cf_n_rad * car.lf_m / car.yaw_inertia_kg_m2])
    # vy from the yaw-rate equation alone (the second row), then the first must hold too
    vy = -(a[1, 1] * r + b[1] * delta) / a[1, 0]
    assert a[0, 0] * vy + a[0, 1] * r + b[0] * delta == pytest.approx(0.0, abs=1e-6)
    e_psi = -(vy - car.lr_m * r) / v   # rear-axle lateral velocity balanced by the heading error
    z = np.array([0.0, e_psi, vy, r, delta])
    for _ in range(40):
        z = model.step(z, swa, kappa)
    assert abs(z[0]) < 1e-6 and z[1] == pytest.approx(e_psi, abs=1e-6)


def test_understeer_gradient_is_the_single_track_formula():
    car = CarModel.from_config(SimConfig())
    k = car.mass_kg / car.wheelbase_m * (car.lr_m / car.cf_n_rad - car.lf_m / car.cr_n_rad)
    assert car.understeer_gradient_rad_s2_m == pytest.approx(k)
    # the identified car understeers as the plant does on the skidpad (1.87 deg/g at 45 km/h, docs/convergence.md)
    assert math.degrees(k) * 9.80665 == pytest.approx(1.87, abs=0.1)


def test_mpc_on_the_ideal_actuator_is_told_the_ideal_model():
    cfg = SimConfig()
    assert told_actuator(cfg.replace("actuator", ideal=True)) == ActuatorModel.ideal()
    told = told_actuator(cfg)
    assert told.dead_time_ticks == round(cfg.mpc.actuator_dead_time_s / 0.05) and told.gain == cfg.mpc.actuator_gain


def test_mpc_beats_the_baseline_tracker_on_the_delayed_dlc_and_stays_smooth():
    track = load_track("dlc")
    cfg = SimConfig()
    base = simulate(track, cfg).metrics
    mpc = simulate(track, cfg.replace("control", tracker="mpc")).metrics
    assert mpc["status"] == "completed"
    assert mpc["max_abs_lateral_error"] < 0.5 * base["max_abs_lateral_error"]
    assert mpc["steering_oscillation"] < 1.1 * base["steering_oscillation"]


def test_mpc_sends_its_command_through_the_loop_and_knows_the_pipeline():
    """The MPC's command is the logged nominal command; told a dead time, it fills its pipeline with
    the commands the loop actually sent."""
    track = load_track("dlc")
    cfg = SimConfig().replace("control", tracker="mpc")
    run = simulate(track, cfg)
    c = run.columns
    assert run.meta["tracker"] == "mpc"
    assert np.all(c["steering_wheel_angle_cmd"] == c["steering_wheel_angle_cmd_nominal"])
    tracker = MpcTracker(track, cfg)
    obs = {k: float(c[k][0]) for k in ("t", "x", "y", "yaw", "vx", "vy", "wz", "ax", "ay", "s", "lateral_error",
                                        "heading_error", "speed", "steering_wheel_angle")}
    tracker.command(dict(obs, steering_wheel_angle_cmd_prev=0.0))
    tracker.command(dict(obs, steering_wheel_angle_cmd_prev=0.25))
    d = tracker.actuator.dead_time_ticks
    assert d == 2 and tracker.pipeline.pending(obs["steering_wheel_angle"]) == [obs["steering_wheel_angle"], 0.25]
