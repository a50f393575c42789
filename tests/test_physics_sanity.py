"""Physics sanity over a sample of the sweep grid: dead time {0.1, 0.3} s x speed {20, 40} km/h x
tracks dlc and rfs_uturn, seed 0, delayed baseline.

No NaN in any column that must be finite, the car never sinks into (or flies off) the road, its
speed stays plausible, and its kinetic energy never grows by more than the drive and gravity could
add. The DLC is driven at a constant speed; rfs_uturn on its own curvature-limited profile scaled by
speed / 25 km/h (its straights' speed). At 40 km/h (31.5 km/h in the 12 m U-turn, 0.65 g) the
rfs_uturn car runs wide and leaves the road with any actuator, ideal included; those runs still
have to obey physics, and must stop with status off_road.
"""
import numpy as np
import pytest

from simcar.config import SimConfig
from simcar.sim import simulate
from simcar.plant.tracks import load_track

GRID = [(track, dead_time, speed) for track in ("dlc", "rfs_uturn") for dead_time in (0.1, 0.3)
        for speed in (20.0, 40.0)]
MAY_BE_NAN = ("predicted_error", "predicted_error_spread", "compensation_authority")   # NaN without a compensator
GROUND_TOLERANCE_M = 0.2
ENERGY_SLACK_J = 50.0
G_M_S2 = 9.81


@pytest.fixture(scope="module")
def runs():
    out = {}
    for track_name, dead_time, speed in GRID:
        track = load_track(track_name)
        cfg = SimConfig().replace("actuator", dead_time_s=dead_time)
        kwargs = {"speed_override_m_s": speed / 3.6} if track_name == "dlc" else {"speed_scale": speed / 25.0}
        out[(track_name, dead_time, speed)] = (track, cfg, simulate(track, cfg, **kwargs))
    return out


@pytest.mark.parametrize("cell", GRID, ids=[f"{t}-{d}s-{v:g}kmh" for t, d, v in GRID])
def test_physics_stays_sane(cell, runs):
    track, cfg, result = runs[cell]
    c = result.columns
    assert len(c["t"]) > 100
    for name, values in c.items():
        if name not in MAY_BE_NAN:
            assert np.all(np.isfinite(values)), f"column {name} holds NaN/inf"

    # the rear-axle centre rides a wheel radius above the road at the projected arc length
    road_z = np.interp(c["s"], track.s_m, track.xyz[:, 2]) + cfg.vehicle.wheel_radius_m
    assert np.max(np.abs(c["z"] - road_z)) <= GROUND_TOLERANCE_M

    speed = np.sqrt(c["vx"] ** 2 + c["vy"] ** 2 + c["vz"] ** 2)
    assert np.max(speed) < 1.5 * np.max(c["v_des"]) + 2.0
    assert np.min(c["vx"]) > -0.5   # never rolls backwards

    # kinetic energy gained per tick <= full drive force x speed x T + potential energy released
    mass, period = cfg.vehicle.mass_kg, cfg.control.control_period_s
    kinetic = 0.5 * mass * speed ** 2
    drive_n = cfg.vehicle.max_drive_torque_nm / cfg.vehicle.wheel_radius_m
    work = drive_n * np.maximum(speed[:-1], speed[1:]) * period + mass * G_M_S2 * np.maximum(0.0, -np.diff(c["z"]))
    excess = np.diff(kinetic) - work
    assert np.max(excess) <= ENERGY_SLACK_J, f"kinetic energy grew {np.max(excess):.0f} J more than possible"

    if result.status != "completed":
        assert result.status == "off_road" and cell[0] == "rfs_uturn" and cell[2] == 40.0
        assert abs(c["lateral_error"][-1]) > cfg.run.max_lateral_error_m
