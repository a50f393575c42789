"""The EPS column (simcar.plant.eps) and the "eps" actuator's timing: what the model says, measured."""
import math

import numpy as np
import pytest

from simcar.config import ActuatorParams, VehicleParams
from simcar.plant.eps import EpsColumn
from simcar.plant.steering_actuator import make_actuator

DT = 1 / 240
ACT, VEH = ActuatorParams(model="eps"), VehicleParams(tyre_model="fiala")
BOOST = 1 / (1 - VEH.power_assist_ratio)
LOAD_N = 3000.0                                     # front axle lateral force of ~3 m/s^2
LOAD_NM = LOAD_N * VEH.trail_m / VEH.steering_ratio  # at the steering wheel


def respond(reference, load_n, seconds=1.0, act=ACT):
    eps = EpsColumn(act, VEH, DT)
    out = np.array([(eps.step(reference, load_n), eps.rate_rad_s, eps.torque_nm)
                    for _ in range(int(seconds / DT))])
    return out[:, 0], out[:, 1], out[:, 2]


STIFFNESS = ACT.eps_kp_nm_rad * BOOST                # column stiffness of the proportional loop (N m/rad)
DEFLECTION = LOAD_NM / STIFFNESS                     # what the aligning moment costs in angle (rad)
DEAD_BAND = ACT.eps_coulomb_friction_nm / STIFFNESS  # what Coulomb friction may leave (rad)


def top_rate(load_nm):
    return min(ACT.rate_limit_rad_s,
               (ACT.eps_max_torque_nm * BOOST - ACT.eps_coulomb_friction_nm - load_nm) / ACT.eps_damping_nms_rad)


def test_a_large_step_runs_at_the_motors_top_speed_and_ends_short_by_the_loads_deflection():
    angle0, rate0, torque0 = respond(2.0, 0.0)
    angle1, rate1, torque1 = respond(2.0, LOAD_N)
    assert top_rate(0.0) == pytest.approx(7.0)                   # Apollo's MKZ 400 deg/s
    assert rate0.max() == pytest.approx(top_rate(0.0), rel=0.01)
    assert rate1.max() == pytest.approx(top_rate(LOAD_NM), rel=0.01)
    assert np.max(np.abs(torque0)) == pytest.approx(ACT.eps_max_torque_nm)   # saturated, never beyond
    assert np.max(np.abs(torque1)) <= ACT.eps_max_torque_nm
    assert DEFLECTION == pytest.approx(0.091, abs=0.002)
    assert angle0[-1] == pytest.approx(2.0, abs=DEAD_BAND + 1e-6)
    assert angle1[-1] == pytest.approx(2.0 - DEFLECTION, abs=DEAD_BAND + 1e-6)
    assert angle1[-1] < angle0[-1] - 0.5 * DEFLECTION


def test_a_cornering_load_deflects_the_column_by_load_over_stiffness_and_an_integrator_would_remove_it():
    angle, _, torque = respond(0.0, LOAD_N, seconds=2.0)
    assert -angle[-1] == pytest.approx(DEFLECTION, abs=DEAD_BAND + 1e-6)   # kept: no integrator by default
    # at the end the demand carries the load through the assist (within Coulomb friction)
    assert torque[-1] * BOOST == pytest.approx(LOAD_NM, abs=ACT.eps_coulomb_friction_nm + 0.05)
    with_integrator = ActuatorParams(model="eps", eps_ki_nm_rad_s=100.0)
    angle_i, _, _ = respond(0.0, LOAD_N, seconds=3.0, act=with_integrator)
    assert 0.5 * DEFLECTION < -angle_i.min() <= 1.05 * DEFLECTION
    assert abs(angle_i[-1]) < 0.1 * DEFLECTION
    # no load: nothing moves (Coulomb friction holds the column)
    still, _, _ = respond(0.0, 0.0)
    assert np.all(still == 0.0)


def test_small_steps_follow_with_the_loop_bandwidth_unloaded_faster_than_loaded():
    free, _, _ = respond(0.3, 0.0)
    loaded, _, _ = respond(0.3, LOAD_N)
    t = np.arange(1, len(free) + 1) * DT
    wn = math.sqrt(STIFFNESS / ACT.eps_column_inertia_kg_m2)
    zeta = ACT.eps_damping_nms_rad / (2.0 * math.sqrt(STIFFNESS * ACT.eps_column_inertia_kg_m2))
    linear_overshoot = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    assert t[np.argmax(free > 0.63 * 0.3)] < 2.0 / wn          # ~41 rad/s natural frequency
    assert 0.0 < free.max() / 0.3 - 1.0 <= linear_overshoot     # friction takes some of the overshoot
    assert np.all(loaded[: int(0.2 / DT)] < free[: int(0.2 / DT)] + 1e-9)


def test_eps_actuator_is_dead_time_only_its_reference_is_the_command_shifted_by_the_dead_time():
    period = 0.05
    params = ActuatorParams(model="eps", dead_time_s=0.2, eps_disturbance_std_rad=0.0, measurement_noise_std_rad=0.0)
    act = make_actuator(params, period, np.random.default_rng(0))
    cmds = np.sin(np.arange(60) * 0.3)
    refs = np.array([act.step(c)[0] for c in cmds])
    np.testing.assert_array_equal(refs[4:], cmds[:-4])
    assert act.effective_delay_s == pytest.approx(0.2)
    assert act.measure(0.3) == 0.3
    noisy = make_actuator(ActuatorParams(model="eps"), period, np.random.default_rng(0))
    assert noisy.measure(0.3) != 0.3
