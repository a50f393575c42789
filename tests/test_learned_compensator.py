"""The learned compensator's do-no-harm stages (prediction low-pass, soft deadband) and its
authority scaling by ensemble spread and input range; the predictor's spread and range excess."""
import math

import numpy as np
import pytest

from simcar.config import SimConfig, validate
from simcar.control.compensators import LearnedCompensator
from simcar.errors import SimcarError
from simcar.learn.nn.data import whole_windows
from simcar.learn.nn.infer import OnlinePredictor, predict_members
from simcar.learn.nn.synthetic import synth_logs
from simcar.learn.nn.train import train_model

ROW = {"steering_wheel_angle_cmd_nominal": 0.0, "steering_wheel_angle": 0.0, "yaw_rate_des": 0.5}


class _Fixed:
    """A predictor that always predicts `e_rad` with members' spread `spread_rad`."""

    horizon_ticks = 4
    features = ()   # reads no column of the row

    def __init__(self, e_rad, spread_rad=0.0, excess=0.0):
        self.e, self.last_spread_rad, self.last_range_excess = e_rad, spread_rad, excess

    def reset(self):
        pass

    def step(self, row):
        return self.e


def _settled_u(predictor, ticks=80, **comp):
    cfg = SimConfig().replace("compensator", **comp)
    c = LearnedCompensator(predictor, cfg)
    return [c.compensate(dict(ROW))[0] for _ in range(ticks)][-1], c


def test_predictions_inside_the_deadband_give_no_compensation():
    assert _settled_u(_Fixed(0.039))[0] == 0.0
    u, _ = _settled_u(_Fixed(0.3))
    kp = SimConfig().compensator.kp
    assert u == pytest.approx(kp * (0.3 - SimConfig().compensator.prediction_deadband_rad), rel=1e-6)
    assert _settled_u(_Fixed(0.039), prediction_deadband_rad=0.0)[0] == pytest.approx(kp * 0.039, rel=1e-6)


def test_low_pass_delays_a_step_in_the_prediction():
    cfg = SimConfig().replace("compensator", prediction_deadband_rad=0.0, kd=0.0)
    fast = LearnedCompensator(_Fixed(0.5), cfg.replace("compensator", prediction_filter_time_constant_s=0.0))
    slow = LearnedCompensator(_Fixed(0.5), cfg)
    pred = fast.predictor
    u_fast, u_slow = [], []
    for k in range(20):
        pred.e = slow.predictor.e = 0.0 if k < 5 else 0.5
        u_fast.append(fast.compensate(dict(ROW))[0])
        u_slow.append(slow.compensate(dict(ROW))[0])
    assert u_slow[6] < u_fast[6] and abs(u_slow[-1] - u_fast[-1]) < 0.01


def test_high_spread_or_inputs_out_of_range_scale_the_compensation_down():
    on = {"spread_full_authority_rad": 0.02, "spread_zero_authority_rad": 0.06}
    full, _ = _settled_u(_Fixed(0.3, spread_rad=0.01), **on)
    half, c = _settled_u(_Fixed(0.3, spread_rad=0.04), **on)
    none, _ = _settled_u(_Fixed(0.3, spread_rad=0.2), **on)
    assert full > 0.1 and half == pytest.approx(0.5 * full, rel=1e-3) and abs(none) < 1e-6
    assert c.authority == pytest.approx(0.5, rel=1e-3) and c.last_spread_rad == 0.04
    assert _settled_u(_Fixed(0.3, spread_rad=0.2))[0] == pytest.approx(full)   # off by default
    out, _ = _settled_u(_Fixed(0.3, excess=0.25), range_margin_std=0.5)
    assert out == pytest.approx(0.5 * full, rel=1e-3)


def test_authority_follows_its_target_without_a_step():
    cfg = SimConfig().replace("compensator", spread_full_authority_rad=0.02, spread_zero_authority_rad=0.06)
    pred = _Fixed(0.3, spread_rad=0.0)
    c = LearnedCompensator(pred, cfg)
    us = [c.compensate(dict(ROW))[0] for _ in range(60)]
    pred.last_spread_rad = 0.5
    us += [c.compensate(dict(ROW))[0] for _ in range(60)]
    assert max(abs(np.diff(us[59:]))) < 0.25 * us[59] and abs(us[-1]) < 1e-3


def test_bad_authority_settings_are_refused():
    with pytest.raises(SimcarError, match="spread_zero_authority_rad"):
        validate(SimConfig().replace("compensator", spread_full_authority_rad=0.05, spread_zero_authority_rad=0.05))
    with pytest.raises(SimcarError, match="prediction_deadband_rad"):
        validate(SimConfig().replace("compensator", prediction_deadband_rad=-0.1))


def test_online_predictor_reports_the_members_spread_and_the_range_excess():
    logs = synth_logs(3, 300)
    art = train_model(logs, "tdnn", ensemble=3, max_epochs=2, horizon=4)
    pred = OnlinePredictor(art)
    log = logs[0]
    w = whole_windows([log], art.features, art.spec.taps, 0, 4)
    members = predict_members(art, w)
    spreads = []
    for k in range(len(log)):
        pred.step({c: log.columns[c][k] for c in log.columns})
        spreads.append(pred.last_spread_rad)
    np.testing.assert_allclose(np.array(spreads)[w.row], members.std(axis=0), atol=1e-9)
    lo, std = art.normalisation.feature_min[0], art.normalisation.feature_std[0]
    row = {c: log.columns[c][-1] for c in log.columns}
    row[art.features[0]] = lo - 2.0 * std
    pred.step(row)
    assert pred.last_range_excess == pytest.approx(2.0) and math.isfinite(pred.last_spread_rad)


def test_the_loop_refuses_a_compensator_that_reads_a_column_it_does_not_log():
    from simcar.plant.tracks import load_track
    from simcar.sim import simulate
    fixed = _Fixed(0.0)
    fixed.features = ("steering_wheel_angle_cmd_nominal", "no_such_column")
    comp = LearnedCompensator(fixed, SimConfig())
    assert comp.columns[:2] == fixed.features
    with pytest.raises(SimcarError, match="compensator learned reads no_such_column"):
        simulate(load_track("dlc"), SimConfig(), compensator=comp)
