"""Physics of the first landing's car (the "contact" tyre preset and the "dead_time" actuator;
tests/test_vehicle_dynamics.py has the tyre model's): the PyBullet MKZ drives straight, turns a round circle of radius L / tan(delta), holds its
speed, climbs the slope; simulate() is deterministic in its seed and stops a car that leaves the road."""
import math

import numpy as np
import pytest

from simcar.config import SimConfig
from simcar.control.drive_by_wire import SpeedController
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.sim import COLUMNS, simulate
from simcar.plant.tracks import load_track
from simcar.plant.vehicle import ackermann_angles

CFG = SimConfig().replace("actuator", model="dead_time").replace("vehicle", tyre_model="contact", suspension="rigid")
L = CFG.vehicle.wheelbase_m
IDEAL = CFG.replace("actuator", ideal=True).replace("sensors", preset="ideal")
"""The ideal actuator read by exact sensors: the command reaches the measured angle exactly."""


def drive_open_loop(delta_rad, v_target_m_s, seconds, v0_m_s, track_name="rfs_straight"):
    """The car alone on a track's ground: road-wheel angle held at `delta_rad`, speed by the PI.

    Returns an array of rows (t, x, y, z, vx, yaw, wz, steer_fl, steer_fr), one per control tick.
    """
    track = load_track(track_name)
    period = CFG.control.control_period_s
    with PyBulletPlant(track, CFG, v0_m_s) as car:
        speed_pi = SpeedController(CFG.control)
        rows = []
        for k in range(int(round(seconds / period))):
            st = car.read_state()
            rows.append((k * period, *st.position_m, st.velocity_m_s[0], st.yaw_rad, st.angular_velocity_rad_s[2],
                         *st.steer_angle_rad))
            throttle, brake = speed_pi.step(v_target_m_s, st.velocity_m_s[0], period)
            car.apply_steering(delta_rad * CFG.vehicle.steering_ratio, period)
            car.apply_drive(throttle, brake, st.velocity_m_s[0])
            car.step()
        return np.array(rows)


def fit_circle(xy):
    """Least-squares circle (algebraic fit): centre and radius."""
    a = np.column_stack([2 * xy[:, 0], 2 * xy[:, 1], np.ones(len(xy))])
    cx, cy, c = np.linalg.lstsq(a, (xy ** 2).sum(axis=1), rcond=None)[0]
    return (cx, cy), math.sqrt(c + cx * cx + cy * cy)


def test_steering_held_straight_keeps_a_straight_line_over_100_m_at_30_kmh():
    v = 30 / 3.6
    run = drive_open_loop(0.0, v, 100 / v + 0.5, v0_m_s=v)
    x, y = run[:, 1], run[:, 2]
    assert x[-1] - x[0] >= 100.0
    assert np.max(np.abs(y)) < 0.1
    assert np.max(np.abs(run[:, 5])) < 0.01   # yaw
    assert np.max(np.abs(run[:, 4] - v)) * 3.6 < 0.5


@pytest.mark.parametrize("delta_rad", [0.1, 0.2])
def test_constant_road_wheel_angle_at_10_kmh_traces_a_round_circle_of_l_over_tan_delta(delta_rad):
    v = 10 / 3.6
    expected = L / math.tan(delta_rad)
    seconds = 1.1 * 2 * math.pi * expected / v   # a little more than a full lap
    run = drive_open_loop(delta_rad, v, seconds, v0_m_s=v)
    steady = run[run[:, 0] > 3.0]
    (cx, cy), radius = fit_circle(steady[:, 1:3])
    assert radius == pytest.approx(expected, rel=0.05)
    # round, not a rectangle: every point lies near the fitted circle
    dist = np.hypot(steady[:, 1] - cx, steady[:, 2] - cy)
    assert np.max(np.abs(dist - radius)) < 0.02 * expected
    # a left turn (positive delta) about a centre on the left of the start, yaw rate v / R
    assert cy == pytest.approx(expected, rel=0.05) and abs(cx) < 0.05 * expected
    assert np.median(steady[:, 6]) == pytest.approx(v / expected, rel=0.05)


def test_front_wheels_take_their_ackermann_angles():
    delta = 0.2
    run = drive_open_loop(delta, 10 / 3.6, 2.0, v0_m_s=10 / 3.6)
    left, right = ackermann_angles(delta, L, CFG.vehicle.track_m)
    assert left > delta > right > 0
    radius = L / math.tan(delta)
    # both front axles point at the turn centre on the rear-axle line
    assert math.tan(left) == pytest.approx(L / (radius - CFG.vehicle.track_m / 2))
    assert math.tan(right) == pytest.approx(L / (radius + CFG.vehicle.track_m / 2))
    assert run[-1, 7] == pytest.approx(left, abs=0.005)
    assert run[-1, 8] == pytest.approx(right, abs=0.005)
    assert ackermann_angles(-delta, L, CFG.vehicle.track_m) == pytest.approx((-right, -left))
    assert ackermann_angles(0.0, L, CFG.vehicle.track_m) == (0.0, 0.0)


def test_reported_position_is_the_rear_axle_centre():
    run = drive_open_loop(0.0, 0.0, 0.05, v0_m_s=0.0)
    assert run[0, 1:4] == pytest.approx([0.0, 0.0, CFG.vehicle.wheel_radius_m], abs=0.01)


@pytest.fixture(scope="module")
def from_rest_run(tmp_path_factory):
    """A 250 m straight at 30 km/h driven from standstill on the ideal actuator."""
    path = tmp_path_factory.mktemp("tracks") / "straight250.toml"
    path.write_text("[track]\nname = 'straight250'\nspeed_kmh = 30.0\n"
                    "[[segment]]\nkind = 'straight'\nlength_m = 250.0\n")
    cfg = IDEAL.replace("run", initial_speed_m_s=0.0)
    return simulate(load_track(path), cfg)


def test_speed_loop_holds_30_kmh_within_half_a_kmh_once_settled(from_rest_run):
    c = from_rest_run.columns
    assert from_rest_run.status == "completed"
    assert np.all(c["v_des"] == pytest.approx(30 / 3.6))
    steady = c["t"] >= 20.0
    assert steady.sum() > 80                      # several seconds of steady driving
    assert np.max(np.abs(c["vx"][steady] - 30 / 3.6)) * 3.6 <= 0.5
    assert np.max(c["vx"]) * 3.6 < 36.0            # bounded overshoot from standstill
    assert np.max(np.abs(c["lateral_error"])) < 0.1


def test_speed_loop_follows_the_speed_change_on_rfs_straight():
    run = simulate(load_track("rfs_straight"), IDEAL)
    c = run.columns
    assert run.status == "completed"
    first = (c["s"] > 10.0) & (c["s"] < 140.0)       # 30 km/h, before the preview sees the change
    assert np.max(np.abs(c["vx"][first] * 3.6 - 30.0)) <= 0.5
    assert np.max(np.abs(c["vx"][first] - c["v_des"][first])) * 3.6 <= 0.5
    assert c["vx"][-1] * 3.6 == pytest.approx(40.0, abs=1.0)


def test_the_car_climbs_rfs_slope_without_stalling():
    track = load_track("rfs_slope")
    run = simulate(track, CFG)
    c = run.columns
    assert run.status == "completed"
    crest = float(track.xyz[:, 2].max()) + CFG.vehicle.wheel_radius_m   # rear-axle height at the top
    assert np.max(c["z"]) >= crest - 0.1
    climbing = (c["s"] > 40.0) & (c["s"] < 110.0)
    assert np.min(c["speed"][climbing]) > 0.8 * 25 / 3.6
    assert np.max(c["pitch"]) > 0.04 or np.min(c["pitch"]) < -0.04   # it really tilted on the grade


@pytest.fixture(scope="module")
def dlc_runs():
    track = load_track("dlc")
    return [simulate(track, CFG.replace("run", seed=seed)) for seed in (3, 3, 4)]


def test_same_seed_gives_identical_columns(dlc_runs):
    a, b, _ = dlc_runs
    assert list(a.columns) == list(COLUMNS)
    for name in COLUMNS:
        np.testing.assert_array_equal(a.columns[name], b.columns[name], err_msg=name)
    assert a.metrics == b.metrics


def test_different_seeds_differ(dlc_runs):
    a, _, c = dlc_runs
    assert a.meta["seed"] == 3 and c.meta["seed"] == 4
    assert not np.array_equal(a.columns["steering_wheel_angle"], c.columns["steering_wheel_angle"])


def test_ideal_actuator_run_has_no_noise_and_follows_its_command():
    run = simulate(load_track("dlc"), IDEAL)
    c = run.columns
    np.testing.assert_array_equal(c["steering_wheel_angle_cmd"], c["steering_wheel_angle_cmd_nominal"])
    # measurement of tick k is the command of tick k - 1 (sensors read before the actuator steps)
    np.testing.assert_allclose(c["steering_wheel_angle"][1:], c["steering_wheel_angle_cmd"][:-1], atol=1e-12)
    assert np.all(c["compensation"] == 0.0) and np.all(np.isnan(c["predicted_error"]))
    assert run.meta["actuator_effective_delay_s"] == 0.0


def test_a_run_that_leaves_the_road_ends_early_with_status_off_road():
    track = load_track("rfs_uturn")
    run = simulate(track, CFG, speed_override_m_s=16.0)
    c = run.columns
    assert run.status == "off_road" and run.meta["status"] == "off_road"
    assert run.metrics["status"] == "off_road"
    assert abs(c["lateral_error"][-1]) > CFG.run.max_lateral_error_m
    assert c["s"][-1] < track.length_m - 1.0
    assert len(c["t"]) > 20 and np.all(np.isfinite(c["x"]))


def test_steering_wheel_torque_is_a_signal_not_a_constant():
    c = simulate(load_track("dlc"), IDEAL).columns
    torque = c["steering_wheel_torque"]
    assert np.all(np.isfinite(torque))
    manoeuvre, straight_after = (c["s"] > 20.0) & (c["s"] < 100.0), c["s"] > 150.0
    # the aligning torque follows the lane changes and dies away on the straight that follows
    assert np.std(torque[manoeuvre]) > 0.1
    assert np.max(np.abs(torque[straight_after])) < 0.01
