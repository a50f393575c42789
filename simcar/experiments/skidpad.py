"""The closed-loop skidpad: understeer gradient measured from outside on the 50 m circle.

Drives the built-in track `skidpad` at a fixed speed with the default tracker; over the steady part
of the circle (the middle of the arc, 55-90 % of the run's time) it takes the mean steering-wheel
angle as a road-wheel angle delta = swa / steering_ratio, the radius actually driven R = mean vx /
mean yaw rate and a_y = vx^2 / R; the understeer gradient is (delta - L / R) / a_y, in deg/g
(SAE J266's constant-radius method, with the radius measured instead of assumed).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from simcar.config import SimConfig
from simcar.plant.tracks import load_track
from simcar.constants import GRAVITY_M_S2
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
    vx, wz = float(np.mean(c["vx"][steady])), float(np.mean(c["wz"][steady]))
    radius = vx / wz
    delta = float(np.mean(c["steering_wheel_angle"][steady])) / cfg.vehicle.steering_ratio
    ay = vx * vx / radius
    return {"speed_kmh": speed_kmh, "status": run.status, "radius_m": radius, "ay_m_s2": ay,
            "understeer_deg_per_g": understeer_deg_per_g(delta, radius, vx, cfg.vehicle.wheelbase_m),
            "max_lateral_error_m": float(np.max(np.abs(c["lateral_error"])))}
