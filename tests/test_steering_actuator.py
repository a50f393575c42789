"""SteeringActuator: dead time, lag, rate and angle limits, backlash, noise, determinism, guards."""
import functools
import math
import subprocess
import sys

import numpy as np
import pytest

from simcar.plant.steering_actuator import make_actuator
from simcar.errors import SimcarError
from simcar.config import ActuatorParams as _ActuatorParams

# these tests are about the first landing's actuator (dead time -> rate limit -> lag -> backlash)
ActuatorParams = functools.partial(_ActuatorParams, model="dead_time")

T = 0.05
CLEAN = dict(lag_tau_s=0.0, rate_limit_rad_s=1e6, backlash_rad=0.0, disturbance_std_rad=0.0,
             measurement_noise_std_rad=0.0)


def make(seed=0, **kw):
    params = ActuatorParams(**{**CLEAN, **kw})
    return make_actuator(params, T, np.random.default_rng(seed))


def run(act, cmds):
    return [act.step(c) for c in cmds]


def outputs(params, period_s, cmds):
    act = make_actuator(params, period_s, np.random.default_rng(0))
    return np.array([act.step(c)[0] for c in cmds])


def step_and_sine(period_s, n_ticks=120):
    t = np.arange(n_ticks) * period_s
    step = np.where(t >= 0.5, 1.0, 0.0)
    sine = 2.0 * np.sin(2 * np.pi * 0.7 * t)
    return {"step": step, "sine": sine}


@pytest.mark.parametrize("period_s", [0.05, 0.02])
@pytest.mark.parametrize("dead_time_s", [0.05, 0.1, 0.2, 0.3])
@pytest.mark.parametrize("signal", ["step", "sine"])
def test_delayed_output_is_the_ideal_output_shifted_by_the_dead_time(period_s, dead_time_s, signal):
    """Rate limit, lag, backlash, disturbance and noise off: the delayed actuator returns, call for
    call, what the ideal actuator returned exactly dead_time_s earlier (and rest before that)."""
    cmds = step_and_sine(period_s)[signal]
    n = round(dead_time_s / period_s)
    ideal = outputs(ActuatorParams(ideal=True), period_s, cmds)
    delayed = outputs(ActuatorParams(dead_time_s=dead_time_s, **CLEAN), period_s, cmds)
    np.testing.assert_array_equal(delayed[n:], ideal[:-n])
    np.testing.assert_array_equal(delayed[:n], 0.0)
    assert ideal[np.argmax(cmds != 0)] == cmds[np.argmax(cmds != 0)]   # the ideal one acts at once


@pytest.mark.parametrize("dead_time_s", [0.05, 0.1, 0.2, 0.3])
def test_dead_time_shifts_a_rate_limited_lagged_actuator_exactly(dead_time_s):
    """With rate limit, lag and backlash on, the dead time still only shifts the response."""
    cmds = step_and_sine(T)["sine"] + step_and_sine(T)["step"]
    shaped = dict(CLEAN, rate_limit_rad_s=3.0, lag_tau_s=0.08, backlash_rad=0.02)
    n = round(dead_time_s / T)
    base = outputs(ActuatorParams(dead_time_s=0.0, **shaped), T, cmds)
    delayed = outputs(ActuatorParams(dead_time_s=dead_time_s, **shaped), T, cmds)
    np.testing.assert_allclose(delayed[n:], base[:-n], rtol=0, atol=1e-12)


def test_a_dead_time_between_ticks_shifts_by_whole_substeps():
    """0.0625 s at T = 0.05 s, 4 substeps: 5 substeps; a step shows 1.25 periods late at the substep."""
    act = make(dead_time_s=0.0625, rate_limit_rad_s=1.0 / (T / 4))   # one unit per substep: a ramp
    out = [act.step(c)[0] for c in [0.0, 1.0, 1.0, 1.0, 1.0]]
    # the step enters at the start of period 1 and comes out 5 substeps later, in period 2's 2nd substep
    assert out[:2] == [0.0, 0.0]
    assert out[2] == pytest.approx(1.0)
    assert act.dead_time_s == pytest.approx(0.0625)


def test_zero_dead_time_shows_the_step_at_once():
    act = make(dead_time_s=0.0)
    assert act.step(1.0) == (1.0, 1.0)


def test_dead_time_rounds_to_the_substep():
    act = make(dead_time_s=0.21, lag_tau_s=0.03, substeps=4)
    assert act.dead_time_s == pytest.approx(17 * T / 4)
    assert act.effective_delay_s == pytest.approx(17 * T / 4 + 0.03)


def test_first_order_lag_reaches_63_percent_after_tau():
    tau = 0.2
    act = make(dead_time_s=0.0, lag_tau_s=tau)
    true = [t for t, _ in run(act, [1.0] * 8)]
    assert true[3] == pytest.approx(1.0 - math.exp(-1.0), abs=1e-12)  # t = 4 T = tau
    assert true[7] == pytest.approx(1.0 - math.exp(-2.0), abs=1e-12)
    assert all(b > a for a, b in zip(true, true[1:]))


def test_rate_limit_caps_the_slope():
    rate = 2.0
    act = make(dead_time_s=0.0, rate_limit_rad_s=rate)
    true = [t for t, _ in run(act, [1.0] * 15)]
    expected = [min(rate * T * (k + 1), 1.0) for k in range(15)]
    assert true == pytest.approx(expected, abs=1e-12)


def test_rate_limit_also_bounds_the_lagged_output():
    act = make(dead_time_s=0.1, lag_tau_s=0.05, rate_limit_rad_s=3.0)
    true = [0.0] + [t for t, _ in run(act, [5.0] * 20 + [-5.0] * 40)]
    assert max(abs(b - a) for a, b in zip(true, true[1:])) <= 3.0 * T + 1e-12


def test_angle_limit_saturates_command_and_output():
    act = make(dead_time_s=0.0, max_swa_rad=8.2, disturbance_std_rad=0.5)
    for cmd in (100.0, -1e300):
        true = [t for t, _ in run(act, [cmd] * 40)]
        assert max(abs(v) for v in true) <= 8.2
        assert abs(true[-1]) > 6.0
    assert act.step(-1e300)[0] >= -8.2


def test_backlash_dead_band():
    act = make(dead_time_s=0.0, backlash_rad=0.2)
    out = [t for t, _ in run(act, [0.05, 0.3, 0.2, 0.05, -0.5, -0.35])]
    assert out == pytest.approx([0.0, 0.2, 0.2, 0.15, -0.4, -0.4], abs=1e-12)


def test_noise_off_is_identical_across_seeds():
    cmds = list(np.sin(np.arange(60) * 0.2) * 3.0)
    a = run(make(seed=1, dead_time_s=0.2, lag_tau_s=0.03, rate_limit_rad_s=7.0), cmds)
    b = run(make(seed=2, dead_time_s=0.2, lag_tau_s=0.03, rate_limit_rad_s=7.0), cmds)
    assert a == b
    assert all(t == m for t, m in a)


def test_fixed_seed_is_identical_and_different_seed_differs():
    cmds = list(np.sin(np.arange(60) * 0.2) * 3.0)

    def noisy(seed):
        return run(make_actuator(ActuatorParams(), T, np.random.default_rng(seed)), cmds)

    assert noisy(7) == noisy(7)
    assert noisy(7) != noisy(8)


def test_disturbance_and_noise_statistics():
    sigma, corr_s, noise = 0.02, 0.5, 0.004
    act = make(dead_time_s=0.0, disturbance_std_rad=sigma, disturbance_corr_time_s=corr_s,
               measurement_noise_std_rad=noise)
    out = np.array(run(act, [0.0] * 20000))
    dist, meas_err = out[:, 0], out[:, 1] - out[:, 0]
    assert dist.std() == pytest.approx(sigma, rel=0.15)
    assert np.corrcoef(dist[:-1], dist[1:])[0, 1] == pytest.approx(math.exp(-T / corr_s), abs=0.02)
    assert meas_err.std() == pytest.approx(noise, rel=0.05)
    assert abs(np.corrcoef(meas_err[:-1], meas_err[1:])[0, 1]) < 0.05


def test_ideal_is_pass_through_and_draws_nothing():
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    act = make_actuator(ActuatorParams(ideal=True), T, rng)
    cmds = [0.3, -2.0, 9.0, -50.0, 1e-3]
    assert run(act, cmds) == [(c, c) for c in np.clip(cmds, -8.2, 8.2)]
    assert rng.bit_generator.state == state
    assert act.effective_delay_s == 0.0 and act.dead_time_s == 0.0


@pytest.mark.parametrize("ideal", [False, True])
def test_nan_and_inf_commands_hold_the_previous_one_and_are_counted(ideal):
    kw = dict(dead_time_s=0.1, lag_tau_s=0.03, rate_limit_rad_s=7.0, ideal=ideal)
    bad = [0.5, 1.0, math.nan, math.inf, 2.0, -math.inf, math.nan]
    held = [0.5, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
    act = make(**kw)
    out = run(act, bad)
    assert out == run(make(**kw), held)
    assert all(math.isfinite(v) for pair in out for v in pair)
    assert act.rejected_commands == 4


def test_nan_before_any_command_holds_the_reset_angle():
    act = make(dead_time_s=0.0)
    act.reset(0.7)
    assert act.step(math.nan) == (0.7, 0.7)
    assert act.rejected_commands == 1


def test_reset_rests_at_the_given_angle():
    act = make(dead_time_s=0.2, lag_tau_s=0.1, rate_limit_rad_s=7.0)
    run(act, [3.0] * 10 + [math.nan])
    act.reset(0.5)
    assert act.rejected_commands == 0
    assert [t for t, _ in run(act, [0.5] * 10)] == pytest.approx([0.5] * 10, abs=1e-12)
    with pytest.raises(SimcarError):
        act.reset(math.nan)


def test_effective_delay_is_dead_time_plus_lag():
    act = make_actuator(ActuatorParams(dead_time_s=0.2, lag_tau_s=0.03), T, np.random.default_rng(0))
    assert act.effective_delay_s == pytest.approx(0.23)


def test_step_returns_python_floats():
    act = make_actuator(ActuatorParams(), T, np.random.default_rng(0))
    t, m = act.step(np.float64(0.4))
    assert type(t) is float and type(m) is float


def test_imports_neither_pybullet_nor_torch():
    code = "import sys, simcar.plant.steering_actuator; sys.exit(bool({'pybullet', 'torch'} & set(sys.modules)))"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_oscillation_floor_is_what_disturbance_and_noise_alone_give():
    from simcar.plant.steering_actuator import oscillation_floor_rad_s
    params = ActuatorParams()
    act = make_actuator(params, T, np.random.default_rng(3))
    measured = np.array([act.step(0.0)[1] for _ in range(40000)])
    rate_rms = float(np.sqrt(np.mean((np.diff(measured) / T) ** 2)))
    assert rate_rms == pytest.approx(oscillation_floor_rad_s(params, T), rel=0.03)
    assert oscillation_floor_rad_s(ActuatorParams(ideal=True), T) == 0.0


def test_eps_oscillation_floor_is_the_noise_when_friction_holds_the_column_against_the_disturbance():
    """The EPS column at rest, its reference the OU disturbance alone: the sensor sees ~only its noise."""
    from simcar.config import VehicleParams
    from simcar.plant.eps import EpsColumn
    from simcar.plant.steering_actuator import oscillation_floor_rad_s
    params = _ActuatorParams()
    assert params.model == "eps"
    eps, rng = EpsColumn(params, VehicleParams(), T / 12), np.random.default_rng(0)
    keep, d, out = math.exp(-T / params.disturbance_corr_time_s), 0.0, []
    for _ in range(4000):
        d = keep * d + params.eps_disturbance_std_rad * math.sqrt(1 - keep * keep) * rng.standard_normal()
        for _ in range(12):
            angle = eps.step(d, 0.0)
        out.append(angle + params.measurement_noise_std_rad * rng.standard_normal())
    rate_rms = float(np.sqrt(np.mean((np.diff(out) / T) ** 2)))
    assert rate_rms == pytest.approx(oscillation_floor_rad_s(params, T), rel=0.1)
