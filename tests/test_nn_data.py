"""Tapped-delay windows: exact target shift, contiguous non-overlapping blocks, train-only scaling."""
import numpy as np
import pytest

from simcar.errors import SimcarError
from simcar.logs import Log
from simcar.learn.nn.data import (FEATURE_PRESETS, Normalisation, block_bounds, horizon_ticks, log_windows,
                            prefix_per_log, resolve_features, split_windows)


def _ramp_log(n=200):
    k = np.arange(n, dtype=float)
    cols = {"t": k * 0.05, "vx": 1000 + k, "steering_wheel_torque": -k,
            "steering_wheel_angle_cmd_nominal": 2 * k, "steering_wheel_angle": k}   # e[k] = k
    return Log(cols, {"control_period_s": 0.05}, None)


def test_windows_hold_past_rows_and_the_error_h_ticks_ahead():
    log = _ramp_log()
    w = log_windows(log, ("vx", "steering_wheel_torque"), taps=5, error_taps=3, horizon=4, start=0, stop=200)
    assert w.row[0] == 4 and w.row[-1] == 195
    assert np.array_equal(w.y, w.row + 4.0)                         # target = e[k + 4]
    assert np.array_equal(w.x[:, :, 0], 1000 + w.row[:, None] + np.arange(-4, 1))   # vx rows k-4 .. k
    assert np.array_equal(w.e_past, w.row[:, None] + np.arange(-2, 1.0))            # e rows k-2 .. k


def test_blocks_are_contiguous_and_share_no_row():
    log = _ramp_log(1000)
    taps, horizon = 6, 4
    blocks = split_windows([log], ("vx",), taps, 0, horizon)
    bounds = block_bounds(1000)
    assert bounds == {"train": (0, 700), "val": (700, 850), "test": (850, 1000)}
    touched = {}
    for name, w in blocks.items():
        assert np.all(np.diff(w.row) == 1)
        rows = set(np.concatenate([np.arange(k - taps + 1, k + horizon + 1) for k in w.row]).tolist())
        lo, hi = bounds[name]
        assert min(rows) >= lo and max(rows) < hi
        touched[name] = rows
    assert not (touched["train"] & touched["test"]) and not (touched["train"] & touched["val"])
    assert not (touched["val"] & touched["test"])


def test_normalisation_is_fitted_on_training_samples_only():
    blocks = split_windows([_ramp_log(1000)], ("vx",), 1, 0, 1)
    norm = Normalisation.fit(blocks["train"])
    assert norm.feature_mean[0] == pytest.approx(blocks["train"].x[:, -1, 0].mean())
    assert norm.feature_mean[0] < 1000 + 700       # the val/test rows would pull it higher
    x, _ = norm.inputs(blocks["train"])
    assert abs(x.mean()) < 1e-9 and x.std() == pytest.approx(1.0)


def test_horizon_must_be_whole_ticks():
    assert horizon_ticks(0.2, 0.05) == 4
    for bad in (0.07, 0.0, -0.1):
        with pytest.raises(SimcarError, match="whole"):
            horizon_ticks(bad, 0.05)


def test_feature_names_and_presets():
    assert resolve_features(None) == FEATURE_PRESETS["default"]
    assert resolve_features(["paper", "yaw_rate_des"]) == FEATURE_PRESETS["paper"] + ("yaw_rate_des",)
    with pytest.raises(SimcarError, match="unknown feature 'speedometer'"):
        resolve_features(["speedometer"])


def test_prefix_per_log_keeps_contiguous_share_of_each_log():
    logs = [_ramp_log(1000), _ramp_log(500)]
    train = split_windows(logs, ("vx",), 2, 0, 1)["train"]
    sub = prefix_per_log(train, 300)
    assert len(sub) == 300
    for i in (0, 1):
        rows = sub.row[sub.log_index == i]
        assert np.all(np.diff(rows) == 1) and rows[0] == train.row[train.log_index == i][0]
    assert abs(np.sum(sub.log_index == 0) - 2 * np.sum(sub.log_index == 1)) <= 3


from hypothesis import assume, given, settings
from hypothesis import strategies as st


@settings(max_examples=40, deadline=None)
@given(n_rows=st.integers(120, 600), taps=st.integers(1, 12), error_taps=st.sampled_from([0, 3]),
       horizon=st.integers(1, 8), case=st.sampled_from(["all", "straight", "curve"]))
def test_any_split_has_exact_shift_and_disjoint_blocks(n_rows, taps, error_taps, horizon, case):
    from simcar.learn.nn.data import min_rows
    assume(n_rows >= min_rows(max(taps, error_taps), horizon))   # shorter logs are refused (tested above)
    log = _ramp_log(n_rows)
    log.columns["steering_wheel_angle_cmd_nominal"] = np.where(np.arange(n_rows) % 50 < 20, 1.0, 0.0)
    log.columns["steering_wheel_angle"] = log.columns["steering_wheel_angle_cmd_nominal"] - np.arange(n_rows)
    blocks = split_windows([log], ("vx",), taps, error_taps, horizon, case)
    span = max(taps, error_taps)
    spans = {}
    for name, w in blocks.items():
        assert np.array_equal(w.y, w.row + horizon)                    # e[k] = k here
        assert np.array_equal(w.x[:, -1, 0], 1000 + w.row)
        if len(w):
            spans[name] = (w.row.min() - span + 1, w.row.max() + horizon)
    names = sorted(spans, key=lambda b: spans[b][0])
    for a, b in zip(names, names[1:]):
        assert spans[a][1] < spans[b][0]
