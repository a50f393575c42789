"""The sensors and the state estimator (simcar.sensing): ideal sensors are the truth, the presets err as
stated, the estimator tracks the truth within its targets, and no controller reads a true column."""
import dataclasses
import math

import numpy as np
import pytest

from simcar.config import SENSOR_PRESETS, SimConfig
from simcar.control.tracker import OBSERVATION_COLUMNS, PreviewTracker
from simcar.logs import EXTRA_COLUMNS, TRUE_PREFIX
from simcar.plant.tracks import load_track
from simcar.control.lateral_model import CarModel
from simcar.sensing.estimator import StateEstimator
from simcar.sensing.sensors import PRESETS, Sensors, sensor_spec
from simcar.sim import simulate

PERIOD_S = 0.05
RTK = SimConfig().replace("sensors", preset="rtk_ins")


def test_the_config_names_every_preset():
    assert SENSOR_PRESETS == tuple(PRESETS)
    assert sensor_spec("ideal") == sensor_spec("rtk_ins", noise_scale=0.0).__class__()


def test_ideal_sensors_report_the_truth_on_every_tick():
    sensors = Sensors(sensor_spec("ideal"), PERIOD_S, np.random.default_rng(0), 0.33)
    m = sensors.measure(1.0, 2.0, 0.3, 0.1, (0.1, 0.2, 9.8), (10.0, 10.0, 10.0, 10.0))
    assert (m.x_m, m.y_m, m.yaw_rad, m.yaw_rate_rad_s, m.pose_age_ticks) == (1.0, 2.0, 0.3, 0.1, 0)
    assert m.specific_force_m_s2 == (0.1, 0.2, 9.8) and m.steering_offset_rad == 0.0


def test_the_pose_arrives_a_latency_late_and_is_held_between_fixes():
    spec = dataclasses.replace(sensor_spec("gnss_mems", noise_scale=0.0), pose_latency_s=0.1, pose_rate_hz=10.0)
    sensors = Sensors(spec, PERIOD_S, np.random.default_rng(0), 0.33)
    xs = [sensors.measure(float(k), 0.0, 0.0, 0.0, (0.0, 0.0, 9.8), (0.0,) * 4) for k in range(8)]
    assert sensors.latency_ticks == 2
    fresh = [k for k, m in enumerate(xs) if m.pose_fresh]
    assert fresh == [2, 4, 6]   # 10 Hz fixes once the first is two ticks old
    for k in fresh:
        assert xs[k].x_m == k - 2
        assert xs[k + 1].x_m == xs[k].x_m   # held until the next fix


def test_per_run_biases_follow_the_seed():
    a = Sensors(sensor_spec("rtk_ins"), PERIOD_S, np.random.default_rng(5), 0.33)
    b = Sensors(sensor_spec("rtk_ins"), PERIOD_S, np.random.default_rng(5), 0.33)
    c = Sensors(sensor_spec("rtk_ins"), PERIOD_S, np.random.default_rng(6), 0.33)
    assert a.gyro_bias_rad_s == b.gyro_bias_rad_s != c.gyro_bias_rad_s
    assert a.steering_offset_rad == b.steering_offset_rad


def test_the_estimator_rejects_a_pose_jump_and_keeps_its_track():
    spec = sensor_spec("rtk_ins")
    model = CarModel.from_config(SimConfig())
    est = StateEstimator(model, spec, PERIOD_S, latency_ticks=1)
    sensors = Sensors(spec, PERIOD_S, np.random.default_rng(0), 0.33)
    v, x = 10.0, 0.0
    rejected = []
    for k in range(80):
        x = v * k * PERIOD_S
        m = sensors.measure(x, 0.0, 0.0, 0.0, (0.0, 0.0, 9.81), (v / 0.33,) * 4)
        if 40 <= k < 60:   # a 0.5 m multipath jump for 1 s
            m.y_m += 0.5
        e = est.update(m, 0.0, v)
        if 40 <= k < 60:
            rejected.append(e.pose_rejected)
    assert sum(rejected) >= 15
    assert abs(e.y_m) < 0.05 and abs(e.x_m - x) < 0.05


def test_the_observation_holds_no_true_column():
    assert not [c for c in OBSERVATION_COLUMNS if c.startswith(TRUE_PREFIX) or c.endswith("_true")]
    assert {c for c in EXTRA_COLUMNS if c.startswith(TRUE_PREFIX)} >= {"true_x", "true_y", "true_lateral_error"}


@pytest.fixture(scope="module")
def rtk_dlc():
    seen = []

    class Recording(PreviewTracker):
        def command(self, obs):
            seen.append(dict(obs))
            return super().command(obs)

    cfg = dataclasses.replace(RTK, run=dataclasses.replace(RTK.run, seed=1))
    run = simulate(load_track("dlc"), cfg, tracker_factory=lambda *a: Recording(*a))
    return run, seen


def test_with_rtk_ins_the_tracker_sees_the_estimate_not_the_truth(rtk_dlc):
    run, seen = rtk_dlc
    c = run.columns
    assert run.status == "completed"
    assert len(seen) == len(c["t"])
    assert set(seen[0]) <= set(OBSERVATION_COLUMNS)
    lateral_seen = np.array([o["lateral_error"] for o in seen])
    np.testing.assert_array_equal(lateral_seen, c["lateral_error"])
    assert not np.array_equal(c["lateral_error"], c["true_lateral_error"])
    # the metrics are the truth's
    assert run.metrics["max_abs_lateral_error"] == pytest.approx(np.max(np.abs(c["true_lateral_error"])))


def test_the_estimator_meets_its_targets_on_the_dlc(rtk_dlc):
    c = rtk_dlc[0].columns
    rms = {k: math.sqrt(np.mean((c[k] - c[TRUE_PREFIX + k]) ** 2)) for k in ("vy", "wz", "lateral_error")}
    assert rms["vy"] <= 0.02          # m/s, the target
    assert rms["wz"] <= math.radians(0.5)
    assert rms["lateral_error"] <= 0.03   # about the pose's own 1.5 cm drift


def _drive_with(faults, seed=1):
    """(true max |lateral error|, status, the estimator's position std per tick, its rejected poses)."""
    from simcar.sensing.faults import sensor_wrapper
    from simcar.sim import Simulation
    cfg = dataclasses.replace(RTK, run=dataclasses.replace(RTK.run, seed=seed))
    stds, errors = [], []
    with Simulation(load_track("dlc"), cfg, sensor_wrapper=sensor_wrapper(faults, PERIOD_S)) as sim:
        while sim.status is None:
            sim.observe()
            sim.act()
            errors.append(sim.rows[-1]["true_lateral_error"])
            stds.append(sim.estimator.position_std_m)
        return max(abs(e) for e in errors), sim.status, np.array(stds), sim.estimator.rejected_poses


@pytest.fixture(scope="module")
def clean_max_error():
    return _drive_with([])[0]


def test_a_gnss_outage_is_dead_reckoned_and_the_car_stays_on_the_road(clean_max_error):
    from simcar.sensing.faults import GnssOutage
    worst, status, stds, _ = _drive_with([GnssOutage(6.0, 10.0)])
    assert status == "completed"
    t = np.arange(len(stds)) * PERIOD_S
    assert stds[(t > 9.5) & (t < 10.0)].min() > 3 * stds[(t > 5.0) & (t < 6.0)].max()   # the covariance grows
    assert stds[(t > 12.0) & (t < 13.0)].max() < 2 * stds[(t > 5.0) & (t < 6.0)].max()  # and shrinks after
    assert worst < clean_max_error + 0.5


def test_a_pose_jump_is_rejected_by_the_gate(clean_max_error):
    from simcar.sensing.faults import PoseJump
    worst, status, _, rejected = _drive_with([PoseJump(8.0, 9.0, dx_m=0.5, dy_m=0.5)])
    assert status == "completed"
    assert rejected >= 15
    assert worst < clean_max_error + 0.05


def test_an_imu_bias_step_and_stale_reports_leave_the_car_on_the_road(clean_max_error):
    from simcar.sensing.faults import ImuBiasStep, StaleReports
    for fault in (ImuBiasStep(5.0, bias_rad_s=math.radians(0.5)), StaleReports(7.0, 8.0)):
        worst, status, _, _ = _drive_with([fault])
        assert status == "completed", fault
        assert worst < clean_max_error + 0.1, fault


def test_what_observe_hands_out_holds_no_truth_and_no_model_trains_on_it():
    from simcar.learn.nn.data import FEATURE_COLUMNS, resolve_features
    from simcar.logs import TRUE_COLUMNS
    from simcar.sim import Simulation
    with Simulation(load_track("dlc"), RTK) as sim:
        row = sim.observe()
        sim.act()
    assert not set(row) & set(TRUE_COLUMNS)
    assert set(TRUE_COLUMNS) <= set(sim.rows[0])   # the log keeps them
    assert not set(FEATURE_COLUMNS) & set(TRUE_COLUMNS)
    with pytest.raises(Exception, match="unknown feature"):
        resolve_features(["true_lateral_error"])


def _crabbing_estimate(side_force: bool) -> float:
    """The estimator's vy after 10 s of a car crabbing at 0.1 m/s without yaw, a side force at its centre of
    mass held by the tyres (the steering that balances their yaw moment), from exact measurements."""
    spec = sensor_spec("rtk_ins", noise_scale=0.0)
    car = CarModel.from_config(SimConfig())
    est = StateEstimator(car, spec, PERIOD_S, latency_ticks=1, side_force=side_force)
    sensors = Sensors(spec, PERIOD_S, np.random.default_rng(0), 0.33)
    v, vy = 10.0, 0.1
    delta = -(car.cr_n_rad * car.lr_m - car.cf_n_rad * car.lf_m) * vy / (v * car.cf_n_rad * car.lf_m)
    for k in range(200):
        t = k * PERIOD_S
        m = sensors.measure(v * t, vy * t, 0.0, 0.0, (0.0, 0.0, 9.81), (v / 0.33,) * 4)
        e = est.update(m, delta * car.steering_ratio, v)
    return e.vy_m_s


def test_the_side_force_state_keeps_a_steady_side_force_from_biasing_vy():
    plain, with_state = _crabbing_estimate(False), _crabbing_estimate(True)
    assert abs(with_state - 0.1) < 0.01
    assert abs(plain - 0.1) > 3 * abs(with_state - 0.1)
