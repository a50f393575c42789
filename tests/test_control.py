"""Control stack: preview tracker, drive-by-wire yaw control (Dataspeed formula), speed PI."""
import math

import pytest

from simcar.config import ControlParams, SimConfig, VehicleParams
from simcar.control.drive_by_wire import DbwSteering, SpeedController, clamp
from simcar.control.tracker import PreviewTracker
from simcar.plant.tracks import load_track

VEH = VehicleParams()
CTL = ControlParams()


def circle_track(tmp_path, radius_m, angle_deg=270.0):
    path = tmp_path / "circle.toml"
    path.write_text(f"""
[track]
name = "circle"
speed_kmh = 20.0
max_lateral_accel_m_s2 = 50.0
[[segment]]
kind = "arc"
radius_m = {radius_m}
angle_deg = {angle_deg}
""")
    return load_track(path)


def steer(track, s, v, lat=0.0, head=0.0, speed=None, params=CTL):
    planner = PreviewTracker(track, SimConfig(control=params), speed_override_m_s=v)
    plan = planner.plan(s, lat, head, v if speed is None else speed)
    swa = DbwSteering(VEH, params).nominal_swa_rad(plan.yaw_rate_des_rad_s, plan.v_des_m_s,
                                                   v if speed is None else speed, plan.yaw_rate_des_rad_s)
    return plan, swa


@pytest.mark.parametrize("v", [2.0, 8.33, 20.0])
def test_straight_path_with_zero_errors_gives_zero_steering(v):
    track = load_track("rfs_straight")
    for s in (0.0, 50.0, 149.0, 250.0):
        plan, swa = steer(track, s, v)
        assert plan.yaw_rate_des_rad_s == 0.0
        assert plan.v_des_m_s == v
        assert swa == 0.0


@pytest.mark.parametrize("radius_m, angle_deg", [(30.0, 270.0), (15.0, 270.0), (50.0, -200.0)])
@pytest.mark.parametrize("v", [3.0, 8.33])
def test_known_curvature_gives_the_kinematic_steering_plus_the_understeer_term(tmp_path, radius_m, angle_deg, v):
    from simcar.control.lateral_model import CarModel
    track = circle_track(tmp_path, radius_m, angle_deg)
    kappa = math.copysign(1.0 / radius_m, angle_deg)
    s = track.length_m / 2
    plan, swa = steer(track, s, v, params=ControlParams(understeer_feedforward=False))
    assert plan.curvature_1_m == pytest.approx(kappa, rel=1e-3)
    assert plan.yaw_rate_des_rad_s == pytest.approx(v * kappa, rel=1e-3)
    assert swa == pytest.approx(14.8 * math.atan(2.85 * kappa), rel=1e-3)
    car = CarModel.from_config(SimConfig())
    plan, swa = steer(track, s, v)   # the default: understeer feedforward on
    assert plan.curvature_1_m == pytest.approx(kappa * (1 + car.understeer_gradient_rad_s2_m * v * v / 2.85), rel=1e-3)
    # the kinematic drive-by-wire on that curvature: small angles give the single-track model's steady state
    assert swa == pytest.approx(14.8 * math.atan(2.85 * plan.curvature_1_m), rel=1e-9)
    assert 14.8 * 2.85 * plan.curvature_1_m == pytest.approx(car.steady_state_swa_rad(kappa, v), rel=1e-3)


def test_lateral_and_heading_errors_steer_back_towards_the_path():
    track = load_track("rfs_straight")
    _, swa_left = steer(track, 50.0, 8.0, lat=0.5)      # left of the path: steer right
    _, swa_right = steer(track, 50.0, 8.0, lat=-0.5)
    _, swa_head = steer(track, 50.0, 8.0, head=0.1)     # pointing left: steer right
    assert swa_left < 0 < swa_right
    assert swa_left == pytest.approx(-swa_right)
    assert swa_head < 0
    # pure pursuit's linearisation: kappa = -2 e / Ld^2 with Ld = max(3 m, 0.8 s * v)
    plan, _ = steer(track, 50.0, 8.0, lat=0.5)
    ld = max(CTL.lookahead_min_m, CTL.lookahead_time_s * 8.0)
    assert plan.curvature_1_m == pytest.approx(-2 * 0.5 / ld ** 2)


def test_lookahead_has_a_floor():
    planner = PreviewTracker(load_track("rfs_straight"), SimConfig())
    assert planner.lookahead_m(0.0) == CTL.lookahead_min_m
    assert planner.lookahead_m(20.0) == pytest.approx(CTL.lookahead_time_s * 20.0)


def test_target_speed_follows_the_profile_scaled_or_overridden():
    track = load_track("rfs_straight")   # 30 km/h then 40 km/h from s = 150 m
    assert PreviewTracker(track, SimConfig()).target_speed_m_s(10.0, 8.0) == pytest.approx(30 / 3.6)
    assert PreviewTracker(track, SimConfig()).target_speed_m_s(200.0, 8.0) == pytest.approx(40 / 3.6)
    assert PreviewTracker(track, SimConfig(), speed_scale=1.2).target_speed_m_s(10.0, 8.0) == pytest.approx(1.2 * 30 / 3.6)
    assert PreviewTracker(track, SimConfig(), speed_override_m_s=5.0).target_speed_m_s(200.0, 8.0) == 5.0


def test_dbw_formula_uses_commanded_speed_below_half_a_metre_per_second():
    dbw = DbwSteering(VEH, CTL)
    w, v_des = 0.2, 4.0
    assert dbw.nominal_swa_rad(w, v_des, 6.0, w) == pytest.approx(14.8 * math.atan(2.85 * w / 6.0))
    assert dbw.nominal_swa_rad(w, v_des, 0.2, w) == pytest.approx(14.8 * math.atan(2.85 * w / v_des))


def test_dbw_clamps_to_the_steering_wheel_limit():
    dbw = DbwSteering(VEH, CTL)
    assert dbw.nominal_swa_rad(5.0, 1.0, 1.0, 0.0) == 8.2
    assert dbw.nominal_swa_rad(-5.0, 1.0, 1.0, 0.0) == -8.2


def test_yaw_rate_feedback_is_off_by_default_and_adds_when_set():
    assert CTL.yaw_rate_feedback_gain == 0.0
    params = ControlParams(yaw_rate_feedback_gain=2.0)
    base = DbwSteering(VEH, CTL).nominal_swa_rad(0.1, 5.0, 5.0, 0.05)
    fb = DbwSteering(VEH, params).nominal_swa_rad(0.1, 5.0, 5.0, 0.05)
    assert fb - base == pytest.approx(2.0 * (0.1 - 0.05))


def test_speed_pi_throttles_when_slow_and_brakes_when_fast():
    pi = SpeedController(CTL)
    throttle, brake = pi.step(10.0, 8.0, 0.05)
    assert throttle == pytest.approx(CTL.speed_kp * 2.0 + CTL.speed_ki * 0.1) and brake == 0.0
    pi.reset()
    throttle, brake = pi.step(5.0, 8.0, 0.05)
    assert throttle == 0.0 and brake > 0.0
    pi.reset()
    assert pi.step(8.0, 8.0, 0.05) == (0.0, 0.0)


def test_speed_pi_outputs_stay_in_range_and_integral_is_clamped():
    pi = SpeedController(CTL)
    for _ in range(10000):
        throttle, brake = pi.step(30.0, 0.0, 0.05)
        assert 0.0 <= throttle <= 1.0 and brake == 0.0
    assert CTL.speed_ki * pi.integral_m == pytest.approx(0.6)   # anti-windup limit
    # 1 m/s too fast: the clamped integral (0.6 of throttle) unwinds until kp * 1 m/s outweighs it,
    # after (0.6 - kp) / ki = 3.1 s; without the clamp it would take 25 min
    outputs = [pi.step(5.0, 6.0, 0.05) for _ in range(200)]
    first_brake = next(k for k, (_, brake) in enumerate(outputs) if brake > 0.0)
    assert first_brake * 0.05 == pytest.approx((0.6 - CTL.speed_kp) / CTL.speed_ki, abs=0.1)


def test_clamp():
    assert clamp(3.0, 2.0) == 2.0 and clamp(-3.0, 2.0) == -2.0 and clamp(1.0, 2.0) == 1.0
