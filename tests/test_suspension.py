"""The raycast car's struts: ride frequency, preload, droop, bump stop, roll stiffness."""
import math

import pytest

from simcar.constants import GRAVITY_M_S2
from simcar.plant.suspension import BUMP_STOP_RATE_FACTOR, roll_stiffness_n_m_rad, strut_for


def test_a_strut_carries_its_corner_at_the_static_height_with_the_stated_ride_frequency_and_damping():
    s = strut_for(4800.0, 1.3, 0.35, 0.08)
    mass = 4800.0 / GRAVITY_M_S2
    assert math.sqrt(s.rate_n_m / mass) / (2 * math.pi) == pytest.approx(1.3)
    assert s.damping_ns_m / (2 * math.sqrt(s.rate_n_m * mass)) == pytest.approx(0.35)
    assert s.force_n(0.0, 0.0) == pytest.approx(4800.0)
    assert s.force_n(-s.droop_m, 0.0) == pytest.approx(0.0, abs=1e-9)
    assert s.force_n(-s.droop_m - 0.05, 0.0) == 0.0   # a strut never pulls
    past = s.force_n(0.1, 0.0) - (4800.0 + s.rate_n_m * 0.1)
    assert past == pytest.approx(BUMP_STOP_RATE_FACTOR * s.rate_n_m * 0.02)


def test_roll_stiffness_of_springs_and_bar():
    assert roll_stiffness_n_m_rad(30000.0, 0.0, 1.6) == pytest.approx(0.5 * 30000.0 * 1.6 ** 2)
    assert roll_stiffness_n_m_rad(30000.0, 10000.0, 1.6) == pytest.approx((15000.0 + 10000.0) * 1.6 ** 2)


def test_the_raycast_gears_inlined_tyre_laws_are_the_tyre_models():
    """The gear's per-wheel constants and its rational form of the load law give tyres'
    load_cornering_stiffness_n_rad at every load (sin(2 atan u) = 2u / (1 + u^2))."""
    from simcar.config import SimConfig
    from simcar.plant.pybullet_plant import PyBulletPlant
    from simcar.plant.raycast_gear import load_stiffness_n_rad
    from simcar.plant.tracks import load_track
    from simcar.plant.tyres import load_cornering_stiffness_n_rad
    cfg = SimConfig()
    with PyBulletPlant(load_track("rfs_straight"), cfg, 0.0) as car:
        gear, vehicle = car.vehicle.gear, car.vehicle
        for w, fz0, cw in zip(gear.wheels, vehicle.static_loads_n, vehicle.wheel_cornering_stiffness_n_rad):
            for fz in (300.0, 0.5 * fz0, fz0, 2.0 * fz0, 4.0 * fz0):
                expected = load_cornering_stiffness_n_rad(fz, cw, fz0, cfg.vehicle.cornering_stiffness_peak_load_ratio)
                assert load_stiffness_n_rad(w.stiffness_scale_n_rad, w.load_ratio_per_n, fz) == pytest.approx(
                    expected, rel=1e-12)
            assert load_stiffness_n_rad(w.stiffness_scale_n_rad, w.load_ratio_per_n, fz0) == pytest.approx(cw, rel=1e-12)
