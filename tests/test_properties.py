"""Property-based checks (hypothesis): the actuator and the compensator stay finite and within limits."""
import functools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from simcar.plant.steering_actuator import make_actuator
from simcar.control.feedforward import FeedforwardCompensator
from simcar.config import ActuatorParams as _ActuatorParams, CompensatorParams

# these tests are about the first landing's actuator (dead time -> rate limit -> lag -> backlash)
ActuatorParams = functools.partial(_ActuatorParams, model="dead_time")

T = 0.05
FAST = settings(max_examples=60, deadline=None)

finite = st.floats(allow_nan=False, allow_infinity=False)
bad = st.sampled_from([math.nan, math.inf, -math.inf])


@st.composite
def actuator_params(draw, disturbed):
    return ActuatorParams(
        dead_time_s=draw(st.floats(0.0, 0.35)),
        lag_tau_s=draw(st.floats(0.0, 0.5)),
        rate_limit_rad_s=draw(st.floats(0.1, 50.0)),
        max_swa_rad=draw(st.floats(0.5, 10.0)),
        backlash_rad=draw(st.floats(0.0, 0.5)),
        disturbance_std_rad=draw(st.floats(0.0, 1.0)) if disturbed else 0.0,
        disturbance_corr_time_s=draw(st.floats(0.01, 5.0)),
        measurement_noise_std_rad=draw(st.floats(0.0, 0.05)),
        substeps=draw(st.integers(1, 8)),
        ideal=draw(st.booleans()) if disturbed else False,
    )


@FAST
@given(actuator_params(disturbed=False), st.lists(finite | bad, min_size=1, max_size=60), st.floats(-20.0, 20.0))
def test_actuator_without_disturbance_respects_angle_and_rate_limits(params, cmds, start):
    act = make_actuator(params, T, np.random.default_rng(0))
    act.reset(start)
    prev = min(max(start, -params.max_swa_rad), params.max_swa_rad)
    for cmd in cmds:
        true, measured = act.step(cmd)
        assert math.isfinite(true) and math.isfinite(measured)
        assert abs(true) <= params.max_swa_rad
        assert abs(true - prev) <= params.rate_limit_rad_s * T * (1 + 1e-9) + 1e-12
        prev = true
    assert act.rejected_commands == sum(not math.isfinite(c) for c in cmds)


@FAST
@given(actuator_params(disturbed=True), st.lists(finite | bad, min_size=1, max_size=60), st.integers(0, 2**32))
def test_actuator_outputs_stay_finite_and_within_the_angle_limit(params, cmds, seed):
    act = make_actuator(params, T, np.random.default_rng(seed))
    for cmd in cmds:
        true, measured = act.step(cmd)
        assert math.isfinite(true) and math.isfinite(measured)
        assert abs(true) <= params.max_swa_rad
        assert abs(measured - true) <= 8 * params.measurement_noise_std_rad


@st.composite
def compensator_params(draw):
    return CompensatorParams(
        kp=draw(st.floats(-5.0, 5.0)),
        ki=draw(st.floats(-5.0, 5.0)),
        kd=draw(st.floats(-1.0, 1.0)),
        yaw_rate_threshold_rad_s=draw(st.floats(0.0, 0.2)),
        max_compensation_rad=draw(st.floats(0.01, 5.0)),
        max_compensation_rate_rad_s=draw(st.floats(0.01, 100.0)),
        max_abs_prediction_rad=draw(st.floats(0.01, 10.0)),
        transfer_time_constant_s=draw(st.floats(0.0, 2.0)),
    )


@FAST
@given(compensator_params(), st.lists(st.tuples(finite | bad, finite | bad), min_size=1, max_size=80))
def test_compensator_stays_within_authority_and_counts_every_rejected_tick(params, ticks):
    comp = FeedforwardCompensator(params, T)
    prev, faults = 0.0, 0
    for e, yaw_rate in ticks:
        u = comp.step(e, yaw_rate)
        assert math.isfinite(u) and abs(u) <= params.max_compensation_rad
        rejected = not (math.isfinite(e) and abs(e) <= params.max_abs_prediction_rad and math.isfinite(yaw_rate))
        if rejected:
            faults += 1
            assert u == 0.0 and comp.mode == "fault"
        else:
            assert abs(u - prev) <= params.max_compensation_rate_rad_s * T * (1 + 1e-9) + 1e-12
            assert comp.mode in ("pi", "pd")
        prev = u
    assert comp.faults == faults


@FAST
@given(compensator_params(), st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), max_size=30),
       bad | st.floats(1.0001, 1e300), st.booleans())
def test_any_nan_inf_or_huge_prediction_gives_zero_and_is_counted(params, history, bad_e, negative):
    comp = FeedforwardCompensator(params, T)
    scale = params.max_abs_prediction_rad
    for e, yaw_rate in history:
        comp.step(e * scale, yaw_rate)
    faults = comp.faults
    huge = (-1.0 if negative else 1.0) * (bad_e * scale if math.isfinite(bad_e) else bad_e)
    assert comp.step(huge, 0.0) == 0.0
    assert comp.faults == faults + 1 and comp.mode == "fault"


class _Scripted:
    """A predictor that returns (or raises) a given sequence of values."""

    horizon_ticks = 4
    features = ()   # reads no column of the row

    def __init__(self, outputs):
        self.outputs = list(outputs)

    def reset(self):
        self.k = 0

    def step(self, row):
        value = self.outputs[self.k]
        self.k += 1
        if value is None:
            raise RuntimeError("model crashed")
        return value


@FAST
@given(st.lists(st.tuples(finite | bad | st.none(), st.floats(-0.5, 0.5), st.floats(-5.0, 5.0)),
                min_size=1, max_size=80))
def test_learned_compensator_gives_zero_for_every_bad_prediction_and_counts_it(ticks):
    from simcar.config import SimConfig
    from simcar.control.compensators import LearnedCompensator

    cfg = SimConfig()
    comp = LearnedCompensator(_Scripted([e for e, _, _ in ticks]), cfg)
    comp.reset()
    limit = cfg.compensator.max_compensation_rad
    for e, yaw_rate, swa in ticks:
        u, e_hat = comp.compensate({"yaw_rate_des": yaw_rate, "steering_wheel_angle_cmd_nominal": swa,
                                    "steering_wheel_angle": swa})
        assert math.isfinite(u) and abs(u) <= limit
        if e is None or not math.isfinite(e) or abs(e) > cfg.compensator.max_abs_prediction_rad:
            assert u == 0.0
    rejected = sum(e is None or (math.isfinite(e) and abs(e) > cfg.compensator.max_abs_prediction_rad)
                   or (e is not None and math.isinf(e)) for e, _, _ in ticks)
    assert comp.faults >= rejected
