"""FeedforwardCompensator: eq. (5) PI/PD values, zero-crossing reset, bumpless switch, authority, guard."""
import math
import subprocess
import sys

import numpy as np
import pytest

from simcar.control.feedforward import FeedforwardCompensator
from simcar.config import CompensatorParams
from simcar.errors import SimcarError

T = 0.05
STRAIGHT, CURVE = 0.0, 1.0  # desired yaw rates (rad/s) below / above the threshold
WIDE = dict(kp=0.5, ki=2.0, kd=0.1, yaw_rate_threshold_rad_s=0.1, max_compensation_rad=10.0,
            max_compensation_rate_rad_s=1e3, max_abs_prediction_rad=3.0, transfer_time_constant_s=0.25)


def make(**kw):
    return FeedforwardCompensator(CompensatorParams(**{**WIDE, **kw}), T)


def run(comp, errors, yaw_rate):
    return [comp.step(e, yaw_rate) for e in errors]


def test_pi_on_straight_road_exact_values():
    comp = make()
    # kp*e + ki*T*sum(e): integrator includes the current sample
    assert run(comp, [0.1, 0.2, 0.3], STRAIGHT) == pytest.approx([0.06, 0.13, 0.21], abs=1e-12)
    assert comp.mode == "pi"


def test_pd_in_curves_exact_values():
    comp = make()
    # kp*e + kd*(e - e_prev)/T; the first tick has no history, so no derivative
    assert run(comp, [0.1, 0.2, 0.15], CURVE) == pytest.approx([0.05, 0.3, -0.025], abs=1e-12)
    assert comp.mode == "pd"


@pytest.mark.parametrize("yaw_rate, mode", [(0.0999, "pi"), (-0.0999, "pi"), (0.1, "pd"), (-0.1, "pd"), (-2.0, "pd")])
def test_threshold_selects_the_law(yaw_rate, mode):
    comp = make()
    comp.step(0.1, yaw_rate)
    assert comp.mode == mode


def test_integrator_resets_when_the_error_crosses_zero():
    comp = make()
    assert run(comp, [0.1, 0.2, -0.1], STRAIGHT) == pytest.approx([0.06, 0.13, -0.06], abs=1e-12)
    comp = make()
    # through an exact zero: the reset happens at the first sample of the other sign
    assert run(comp, [0.1, 0.0, -0.1, -0.1], STRAIGHT) == pytest.approx([0.06, 0.01, -0.06, -0.07], abs=1e-12)


def test_integrator_is_clamped_to_the_authority():
    comp = make(kp=0.0, max_compensation_rad=0.5)
    run(comp, [1.0] * 100, STRAIGHT)
    # without the clamp the integral would be 10 rad and take 95 ticks to unwind
    assert comp.step(-0.0, STRAIGHT) == pytest.approx(0.5)
    assert comp.step(-1.0, STRAIGHT) == pytest.approx(-0.1)


def test_bumpless_pi_to_pd_decays_the_integral_into_the_new_law():
    tau = 0.25
    comp = make(transfer_time_constant_s=tau)
    pi_out = run(comp, [0.2] * 20, STRAIGHT)
    assert pi_out[-1] == pytest.approx(0.1 + 2.0 * T * 0.2 * 20)  # 0.5
    pd_out = run(comp, [0.2] * 30, CURVE)
    keep = math.exp(-T / tau)
    # no derivative kick (e_prev carried from PI) and no jump: 0.5 decays onto the PD value 0.1
    expected = [0.1 + 0.4 * keep ** i for i in range(30)]
    assert pd_out == pytest.approx(expected, abs=1e-12)


def test_bumpless_pd_to_pi_starts_from_the_last_output():
    comp = make()
    pd_out = run(comp, [0.0, 0.3], CURVE)  # 0.15 + 0.1*0.3/0.05 = 0.75
    assert pd_out[-1] == pytest.approx(0.75)
    pi_out = run(comp, [0.3] * 40, STRAIGHT)
    # continuous at the switch, then the fresh PI law (integrator restarted) plus a decaying offset
    keep = math.exp(-T / 0.25)
    offset = 0.75 - (0.15 + 2.0 * T * 0.3)
    expected = [0.15 + 2.0 * T * 0.3 * (i + 1) + offset * keep ** i for i in range(40)]
    assert pi_out[0] == pytest.approx(0.75)
    assert pi_out == pytest.approx(expected, abs=1e-12)


def test_switching_back_and_forth_never_jumps_more_than_the_rate_limit():
    comp = make(max_compensation_rate_rad_s=2.0)
    rng = np.random.default_rng(0)
    out = [0.0]
    for k in range(200):
        out.append(comp.step(0.5 * math.sin(0.1 * k) + 0.05 * rng.standard_normal(), CURVE if k % 7 < 3 else STRAIGHT))
    assert np.abs(np.diff(out)).max() <= 2.0 * T + 1e-12


def test_authority_magnitude_and_rate():
    comp = make(kp=10.0, ki=0.0, max_compensation_rad=1.5, max_compensation_rate_rad_s=10.0)
    out = run(comp, [2.9] * 6, STRAIGHT)
    assert out == pytest.approx([0.5, 1.0, 1.5, 1.5, 1.5, 1.5], abs=1e-12)
    out = run(comp, [-2.9] * 8, CURVE)
    assert out[-1] == pytest.approx(-1.5)
    assert np.abs(np.diff([1.5] + out)).max() <= 0.5 + 1e-12


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 3.0001, -1e9])
def test_guard_gives_exact_zero_counts_and_restarts_cleanly(bad):
    comp = make()
    run(comp, [0.2] * 10, STRAIGHT)
    assert comp.step(bad, STRAIGHT) == 0.0
    assert comp.faults == 1 and comp.mode == "fault"
    # restarts as a fresh compensator would
    after = run(comp, [0.1, 0.2, 0.15], CURVE)
    assert after == run(make(), [0.1, 0.2, 0.15], CURVE)
    assert comp.faults == 1


def test_guard_limit_is_inclusive_and_yaw_rate_is_guarded():
    comp = make()
    assert comp.step(3.0, STRAIGHT) != 0.0
    assert comp.faults == 0
    assert comp.step(0.1, math.nan) == 0.0
    assert comp.faults == 1


def test_reset_clears_state_and_faults():
    comp = make()
    run(comp, [0.2, math.nan, 0.3], STRAIGHT)
    comp.reset()
    assert comp.faults == 0 and comp.mode == "pi"
    assert run(comp, [0.1, 0.2, 0.3], STRAIGHT) == pytest.approx([0.06, 0.13, 0.21], abs=1e-12)


def test_accepts_numpy_scalars_and_returns_python_float():
    out = make().step(np.float32(0.1), np.float64(0.0))
    assert type(out) is float


def test_negative_transfer_time_constant_is_rejected():
    with pytest.raises(SimcarError, match="transfer_time_constant_s"):
        make(transfer_time_constant_s=-1.0)


def test_default_params_give_the_laws_own_outputs():
    """The shipped gains: on a straight (PI) u = kp e + ki T sum(e); in a curve (PD) u = kp e + kd de/dt,
    with no derivative on the first tick."""
    p = CompensatorParams()
    straight = FeedforwardCompensator(p, T)
    out = [straight.step(0.1, 0.0) for _ in range(3)]
    assert straight.mode == "pi"
    assert out == pytest.approx([p.kp * 0.1 + p.ki * T * 0.1 * (k + 1) for k in range(3)], abs=1e-12)
    curve = FeedforwardCompensator(p, T)
    errors = [0.1, 0.2, 0.3]
    out = [curve.step(e, 10 * p.yaw_rate_threshold_rad_s) for e in errors]
    assert curve.mode == "pd"
    assert out == pytest.approx([p.kp * 0.1] + [p.kp * e + p.kd * 0.1 / T for e in errors[1:]], abs=1e-12)


def test_imports_neither_pybullet_nor_torch():
    code = "import sys, simcar.control.feedforward; sys.exit(bool({'pybullet', 'torch'} & set(sys.modules)))"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
