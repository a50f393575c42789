"""The EPS column (simcar.plant.eps) and the "eps" actuator's timing: what the model says, measured."""
import numpy as np
import pytest

from simcar.config import ActuatorParams, VehicleParams
from simcar.plant.eps import EpsColumn
from simcar.plant.steering_actuator import SteeringActuator

DT = 1 / 240
ACT, VEH = ActuatorParams(model="eps"), VehicleParams(tyre_model="fiala")
BOOST = 1 / (1 - VEH.power_assist_ratio)
LOAD_N = 3000.0                                     # front axle lateral force of ~3 m/s^2
LOAD_NM = LOAD_N * VEH.trail_m / VEH.steering_ratio  # at the steering wheel


def respond(reference, load_n, seconds=1.0):
    eps = EpsColumn(ACT, VEH, DT)
    out = np.array([(eps.step(reference, load_n), eps.rate_rad_s, eps.torque_nm)
                    for _ in range(int(seconds / DT))])
    return out[:, 0], out[:, 1], out[:, 2]


def top_rate(load_nm):
    return (ACT.eps_max_torque_nm * BOOST - ACT.eps_coulomb_friction_nm - load_nm) / ACT.eps_damping_nms_rad


def test_a_large_step_is_rate_limited_by_the_torque_limit_and_the_load_slows_it_as_the_model_says():
    angle0, rate0, torque0 = respond(2.0, 0.0)
    angle1, rate1, torque1 = respond(2.0, LOAD_N, seconds=1.5)
    assert top_rate(0.0) == pytest.approx(7.1, abs=0.1)          # like the old 7 rad/s rate limit
    assert rate0.max() == pytest.approx(top_rate(0.0), rel=0.03)
    assert rate1.max() == pytest.approx(top_rate(LOAD_NM), rel=0.03)
    assert np.max(np.abs(torque0)) == pytest.approx(ACT.eps_max_torque_nm)   # saturated, never beyond
    assert np.max(np.abs(torque1)) <= ACT.eps_max_torque_nm
    t = np.arange(1, len(angle1) + 1) * DT
    t90_free, t90_loaded = t[np.argmax(angle0 > 1.8)], t[np.argmax(angle1 > 1.8)]
    assert t90_loaded - t90_free == pytest.approx(1.8 / top_rate(LOAD_NM) - 1.8 / top_rate(0.0), abs=0.04)
    assert angle0[-1] == pytest.approx(2.0, abs=0.01) and angle1[-1] == pytest.approx(2.0, abs=0.01)


def test_a_cornering_load_deflects_the_column_by_about_load_over_stiffness_then_the_integrator_removes_it():
    angle, _, torque = respond(0.0, LOAD_N, seconds=2.0)
    static = LOAD_NM / (ACT.eps_kp_nm_rad * BOOST)     # deflection of the proportional loop alone
    peak = -angle.min()
    assert 0.5 * static < peak <= 1.05 * static
    assert abs(angle[-1]) < 0.1 * peak
    # at the end the demand carries the load through the assist (within Coulomb friction)
    assert torque[-1] * BOOST == pytest.approx(LOAD_NM, abs=ACT.eps_coulomb_friction_nm + 0.05)
    # no load: nothing moves (Coulomb friction holds the column)
    still, _, _ = respond(0.0, 0.0)
    assert np.all(still == 0.0)


def test_small_steps_follow_with_the_loop_bandwidth_unloaded_faster_than_loaded():
    free, _, _ = respond(0.1, 0.0)
    loaded, _, _ = respond(0.1, LOAD_N)
    t = np.arange(1, len(free) + 1) * DT
    t63 = t[np.argmax(free > 0.063)]
    assert t63 < 0.05                                  # ~kp * boost / b = 55 rad/s bandwidth
    assert free.max() < 0.1 * 1.15                     # little overshoot
    assert np.all(loaded[: int(0.2 / DT)] < free[: int(0.2 / DT)] + 1e-9)


def test_eps_actuator_is_dead_time_only_its_reference_is_the_command_shifted_by_the_dead_time():
    period = 0.05
    params = ActuatorParams(model="eps", dead_time_s=0.2, eps_disturbance_std_rad=0.0, measurement_noise_std_rad=0.0)
    act = SteeringActuator(params, period, np.random.default_rng(0))
    cmds = np.sin(np.arange(60) * 0.3)
    refs = np.array([act.step(c)[0] for c in cmds])
    np.testing.assert_array_equal(refs[4:], cmds[:-4])
    assert act.effective_delay_s == pytest.approx(0.2)
    assert act.measure(0.3) == 0.3
    noisy = SteeringActuator(ActuatorParams(model="eps"), period, np.random.default_rng(0))
    assert noisy.measure(0.3) != 0.3
