"""The "fiala" tyre car against the linear single-track model with the same parameters: understeer
gradient on a 50 m circle, yaw-rate step at 30 km/h, straight-line drift, the 6 % slope."""
import math

import numpy as np
import pybullet as p
import pytest

from simcar.config import SimConfig
from simcar.experiments.skidpad import DEG_PER_G, constant_steer_understeer, drive_open_loop, skidpad_understeer
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.tracks import load_track
from simcar.plant.tyres import understeer_gradient_rad_per_m_s2
from simcar.sim import simulate

# steering held by the joints (no EPS, no dead time): the car alone
CFG = SimConfig().replace("actuator", model="dead_time", ideal=True).replace("vehicle", tyre_model="fiala")
FULL = SimConfig().replace("vehicle", tyre_model="fiala").replace("actuator", model="eps")   # tyres + EPS
L = CFG.vehicle.wheelbase_m


def test_load_transfer_raises_the_understeer_gradient_towards_the_limit_and_not_near_the_straight():
    """The raycast car's tyres lose cornering stiffness on the inner side faster than they gain it
    on the outer (Pacejka's sin(2 atan) law), and the front axle carries most of the roll stiffness."""
    rise = {}
    for kmh in (25, 45):
        dynamic, _ = constant_steer_understeer(CFG, kmh)
        static, _ = constant_steer_understeer(CFG.replace("vehicle", tyre_loads="static"), kmh)
        rise[kmh] = dynamic / static - 1.0
    assert rise[45] > 0.03 and rise[45] > 3.0 * abs(rise[25]), rise


@pytest.mark.parametrize("rear_n_rad", [1.4e5, 6.0e4])
def test_understeer_gradient_on_a_50_m_circle_matches_the_single_track_model(rear_n_rad):
    # the single-track model has no load transfer: the tyres see their static loads here
    cfg = CFG.replace("vehicle", cornering_stiffness_rear_n_rad=rear_n_rad, tyre_loads="static")
    measured = {}
    for kmh in (25, 35, 45):
        measured[kmh], (mass, com, _) = constant_steer_understeer(cfg, kmh)
        linear = understeer_gradient_rad_per_m_s2(mass, L, com, cfg.vehicle.cornering_stiffness_front_n_rad,
                                                  rear_n_rad) * DEG_PER_G
        # the oversteering car nears its sliding rear at 45 km/h (3.1 m/s^2), where the brush tyre's
        # fall-off makes it oversteer more than the linear model says
        if rear_n_rad == 1.4e5 or kmh < 45:
            assert measured[kmh] == pytest.approx(linear, rel=0.2), (kmh, measured, linear)
    if rear_n_rad == 1.4e5:
        assert all(0.5 <= k <= 6.0 for k in measured.values())
    else:
        assert all(k < 0.5 - 1.0 for k in measured.values())   # >= 1 deg/g towards oversteer


def single_track_yaw_rate(cfg, mass, com, iz, v, delta, seconds, dt=1e-3):
    """Linear single-track model with the same stiffnesses, loads, inertia and relaxation length."""
    p = cfg.vehicle
    lr, lf, cf, cr, sigma = com, L - com, p.cornering_stiffness_front_n_rad, p.cornering_stiffness_rear_n_rad, \
        p.relaxation_length_m
    vy = r = af = ar = 0.0
    out = []
    for k in range(int(seconds / dt)):
        af += dt * v / sigma * ((vy + lf * r) / v - delta(k * dt) - af)
        ar += dt * v / sigma * ((vy - lr * r) / v - ar)
        fyf, fyr = -cf * af, -cr * ar
        vy += dt * ((fyf + fyr) / mass - v * r)
        r += dt * (lf * fyf - lr * fyr) / iz
        out.append((k * dt, r))
    return np.array(out)


def rise_and_overshoot(t, y, t0):
    final = np.mean(y[t > t[-1] - 0.5])
    after = t >= t0
    t10 = t[after][np.argmax(y[after] > 0.1 * final)]
    t90 = t[after][np.argmax(y[after] > 0.9 * final)]
    return t90 - t10, max(0.0, (y[after].max() - final) / final)


def test_yaw_rate_step_at_30_kmh_matches_the_single_track_model():
    cfg = CFG.replace("control", control_period_s=1 / 240, physics_hz=240.0, solver_substeps=2)   # state every step; Bullet at 480 Hz
    v, delta, t0 = 30 / 3.6, 0.03, 0.5
    step = lambda t: delta if t >= t0 else 0.0              # noqa: E731
    run, (mass, com, iz) = drive_open_loop(cfg, step, v, 3.0)
    # the model is driven by the road-wheel angle the joints actually took (their motors lag ~0.05 s)
    model = single_track_yaw_rate(cfg, mass, com, iz, v, lambda t: np.interp(t, run[:, 0], run[:, 5]), 3.0)
    rise_sim, over_sim = rise_and_overshoot(run[:, 0], run[:, 4], t0)
    rise_lin, over_lin = rise_and_overshoot(model[:, 0], model[:, 1], t0)
    assert rise_sim == pytest.approx(rise_lin, rel=0.2)
    assert over_sim == pytest.approx(over_lin, rel=0.2, abs=0.01)
    assert np.mean(run[run[:, 0] > 2.5, 4]) == pytest.approx(np.mean(model[model[:, 0] > 2.5, 1]), rel=0.1)


def test_steering_held_straight_drifts_less_than_0_1_m_over_100_m():
    v = 30 / 3.6
    run, _ = drive_open_loop(CFG, lambda t: 0.0, v, 100 / v + 0.5)
    assert run[-1, 1] - run[0, 1] >= 100.0
    assert np.max(np.abs(run[:, 2])) < 0.1


GRADE_TOML = """[track]
name = "grade"
[[segment]]
kind = "straight"
length_m = 30.0
[[segment]]
kind = "straight"
length_m = 150.0
grade = 0.05
"""


def test_steering_held_straight_up_a_5_percent_grade_on_the_mesh_road_drifts_less_than_0_2_m(tmp_path):
    """The triangle-mesh road carries the car nearly as the plane does (its contact is impulsive: see
    simcar.plant.road.COLLISION_STRIPS and simcar.plant.rigid_gear.TYRE_LOAD_FILTER_S). Measured:
    0.15 m, most of it at the abrupt grade change; 0.29 m before the mesh and load fixes."""
    (tmp_path / "grade.toml").write_text(GRADE_TOML)
    v = 40 / 3.6
    run, _ = drive_open_loop(CFG, lambda t: 0.0, v, 130 / v, track=str(tmp_path / "grade.toml"))
    assert run[-1, 1] - run[0, 1] >= 125.0
    assert np.max(np.abs(run[:, 2])) < 0.2


def test_the_full_plant_holds_and_climbs_the_6_percent_slope():
    track = load_track("rfs_slope")
    run = simulate(track, FULL)
    c = run.columns
    assert run.status == "completed"
    assert np.max(c["z"]) >= float(track.xyz[:, 2].max()) + CFG.vehicle.wheel_radius_m - 0.1
    climbing = (c["s"] > 40.0) & (c["s"] < 110.0)
    assert np.min(c["speed"][climbing]) > 0.8 * 25 / 3.6
    # parked on the grade with the brakes on, the car does not slide down or sideways
    cfg = FULL
    i = int(np.searchsorted(track.s_m, 75.0))
    assert track.grade[i] == pytest.approx(0.06)
    with PyBulletPlant(track, cfg, 0.0) as car:
        pose = p.getQuaternionFromEuler([0.0, -math.atan(0.06), float(track.heading_rad[i])])
        car.vehicle.reset_pose(track.xyz[i] + [0.0, 0.0, cfg.vehicle.wheel_radius_m + 0.003], pose, 0.0)
        for _ in range(10):     # settle
            car.apply_drive(0.0, 0.5, 0.0)
            car.step()
        start = car.read_state().position_m
        for _ in range(40):
            car.apply_steering(0.0, cfg.control.control_period_s)
            car.apply_drive(0.0, 0.5, 0.0)
            car.step()
        end = car.read_state().position_m
    assert math.dist(start[:2], end[:2]) < 0.05


def test_skidpad_in_closed_loop_understeers_0_5_to_6_deg_per_g_and_a_softer_rear_turns_it_towards_oversteer():
    """Measured from outside, as a test engineer would: the default plant and tracker on the 50 m circle."""
    cfg = SimConfig()
    default = {kmh: skidpad_understeer(cfg, kmh) for kmh in (30.0, 40.0, 50.0, 60.0)}
    soft = {kmh: skidpad_understeer(cfg.replace("vehicle", cornering_stiffness_rear_n_rad=6.0e4), kmh)
            for kmh in (30.0, 40.0, 50.0)}
    for kmh in (30.0, 40.0, 50.0):
        assert default[kmh]["status"] == "completed" and abs(default[kmh]["radius_m"] - 50.0) < 2.0
        assert 0.5 <= default[kmh]["understeer_deg_per_g"] <= 6.0, default
        assert soft[kmh]["understeer_deg_per_g"] <= default[kmh]["understeer_deg_per_g"] - 1.0, (default, soft)
    # past the linear range the gradient grows smoothly with a_y (the tyres saturate progressively)
    gradients = [default[kmh]["understeer_deg_per_g"] for kmh in (30.0, 40.0, 50.0, 60.0)]
    assert all(b > a for a, b in zip(gradients, gradients[1:])) and gradients[-1] < 2 * gradients[0]
    assert default[60.0]["status"] == "completed" and default[60.0]["ay_m_s2"] > 5.0


def test_the_plant_takes_its_mass_from_the_config_and_refuses_a_geometry_its_urdf_lacks():
    from simcar.errors import SimcarError
    from simcar.plant.pybullet_plant import PyBulletPlant
    from simcar.plant.tracks import load_track
    track = load_track("dlc")
    with PyBulletPlant(track, CFG, 8.0) as plant:
        nominal = plant.vehicle.mass_kg, plant.vehicle.yaw_inertia_kg_m2
    with PyBulletPlant(track, CFG.replace("vehicle", mass_kg=2136.0), 8.0) as plant:   # four people aboard
        assert plant.vehicle.mass_kg == pytest.approx(2136.0)
        assert plant.vehicle.yaw_inertia_kg_m2 > nominal[1]
    assert nominal[0] == pytest.approx(CFG.vehicle.mass_kg)
    with pytest.raises(SimcarError, match="wheelbase_m"):
        PyBulletPlant(track, CFG.replace("vehicle", wheelbase_m=2.9), 8.0)
