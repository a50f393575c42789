"""The closed-loop skidpad: understeer gradient measured from outside on the 50 m circle.

Drives the built-in track `skidpad` at a fixed speed with the default tracker; over the steady part
of the circle (the middle of the arc, 55-90 % of the run's time) it takes the mean steering-wheel
angle as a road-wheel angle delta = swa / steering_ratio, the radius actually driven R = mean vx /
mean yaw rate and a_y = vx^2 / R; the understeer gradient is (delta - L / R) / a_y, in deg/g
(SAE J266's constant-radius method, with the radius measured instead of assumed).

`constant_steer_understeer` is the open-loop counterpart: the road-wheel angle held by the joints
(no tracker, no EPS), the speed by the PI, the radius measured once the car has settled.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from simcar.config import SimConfig
from simcar.control.drive_by_wire import SpeedController
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.tracks import load_track
from simcar.constants import GRAVITY_M_S2
from simcar.logs import true_column
from simcar.sim import simulate

DEG_PER_G = math.degrees(1.0) * GRAVITY_M_S2
STEADY_FRACTION = (0.55, 0.9)
"""The part of the run (by time) taken as steady cornering."""


def understeer_deg_per_g(delta_rad: float, radius_m: float, speed_m_s: float, wheelbase_m: float) -> float:
    """Road-wheel angle beyond L / R per lateral acceleration v^2 / R, in deg/g."""
    return (delta_rad - wheelbase_m / radius_m) / (speed_m_s * speed_m_s / radius_m) * DEG_PER_G


def skidpad_understeer(cfg: SimConfig, speed_kmh: float) -> dict[str, Any]:
    """One run on the skidpad at `speed_kmh`: status, radius (m), a_y (m/s^2), understeer (deg/g)."""
    run = simulate(load_track("skidpad"), cfg, speed_override_m_s=speed_kmh / 3.6, label="skidpad")
    c = run.columns
    n = len(c["t"])
    steady = slice(int(STEADY_FRACTION[0] * n), int(STEADY_FRACTION[1] * n))
    vx, wz = float(np.mean(true_column(c, "vx")[steady])), float(np.mean(true_column(c, "wz")[steady]))
    radius = vx / wz
    delta = float(np.mean(c["steering_wheel_angle"][steady])) / cfg.vehicle.steering_ratio
    ay = vx * vx / radius
    return {"speed_kmh": speed_kmh, "status": run.status, "radius_m": radius, "ay_m_s2": ay,
            "understeer_deg_per_g": understeer_deg_per_g(delta, radius, vx, cfg.vehicle.wheelbase_m),
            "max_lateral_error_m": float(np.max(np.abs(true_column(c, "lateral_error"))))}


def drive_open_loop(cfg: SimConfig, delta_of_t, v_m_s: float, seconds: float, track: str = "rfs_straight"):
    """Road-wheel angle delta_of_t(t) (rad) held by the steering joints, speed v_m_s held by the PI, for
    `seconds`; returns rows (t s, x m, y m, vx m/s, yaw rate rad/s, delta rad) per control tick and the
    car's (mass kg, CG ahead of the rear axle m, yaw inertia kg m^2)."""
    period = cfg.control.control_period_s
    with PyBulletPlant(load_track(track), cfg, v_m_s) as car:
        pi = SpeedController(cfg.control)
        rows, last = [], None
        for k in range(int(round(seconds / period))):
            st = car.read_state()
            rows.append((k * period, st.position_m[0], st.position_m[1], st.velocity_m_s[0],
                         st.angular_velocity_rad_s[2], 0.5 * sum(st.steer_angle_rad)))
            throttle, brake = pi.step(v_m_s, st.velocity_m_s[0], period)
            target = delta_of_t(k * period) * cfg.vehicle.steering_ratio
            if target != last:   # the joints move at the rate that reaches a new target within one period
                car.apply_steering(target, period)
                last = target
            car.apply_drive(throttle, brake, st.velocity_m_s[0])
            car.step()
        geometry = (car.vehicle.mass_kg, car.vehicle.com_from_rear_axle_m, car.vehicle.yaw_inertia_kg_m2)
    return np.array(rows), geometry


def constant_steer_understeer(cfg: SimConfig, kmh: float, radius_m: float = 50.0):
    """Understeer gradient (deg/g) of a constant road-wheel angle aimed at a `radius_m` circle at `kmh`
    (L / R plus a guess of the understeer term), measured on the radius driven after 5 s of 9; returns it
    and the car's geometry (`drive_open_loop`)."""
    wheelbase = cfg.vehicle.wheelbase_m
    v = kmh / 3.6
    delta = wheelbase / radius_m + 0.003 * v * v / radius_m
    run, geometry = drive_open_loop(cfg, lambda t: delta, v, 9.0)
    steady = run[run[:, 0] > 5.0]
    radius = steady[:, 3].mean() / steady[:, 4].mean()
    return understeer_deg_per_g(delta, radius, v, wheelbase), geometry
