"""Identify the car the controllers are told: the axle cornering stiffnesses of the linear single-track
model, from a collection's measured signals (`simcar identify`).

The car's mass, yaw inertia and centre-of-mass position are the spec sheet's (`[mpc]`'s model values);
what the tyres do is fitted. With the lateral velocity at the centre of mass vy = vy_axle + l_r r
(vy_axle the log's estimate at the rear axle), the slip angles are alpha_f = delta - (vy + l_f r) / vx
and alpha_r = -(vy - l_r r) / vx, and the model says (Rajamani, Vehicle Dynamics and Control, eq. 2.31)

    m a_y      = C_f alpha_f + C_r alpha_r
    I_z dr/dt  = l_f C_f alpha_f - l_r C_r alpha_r

Both are linear in (C_f, C_r): one least-squares fit over every sample above MIN_SPEED_M_S, each
equation divided by the spread of its left side. dr/dt is a Savitzky-Golay derivative of the
measured yaw rate; a_y the accelerometer's (it also sees the body's roll, a bias of a few per cent).
Pure NumPy/SciPy.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from scipy.signal import savgol_filter

from simcar.logs import Log

MIN_SPEED_M_S = 3.0
"""Samples below this speed are left out (the slip angles divide by it)."""
DERIVATIVE_WINDOW_TICKS = 7
"""Window of the yaw rate's Savitzky-Golay derivative (ticks; quadratic fit)."""


def identify_car(logs: list[Log], mass_kg: float, yaw_inertia_kg_m2: float, lf_m: float, lr_m: float,
                 steering_ratio: float) -> dict[str, Any]:
    """The fitted axle cornering stiffnesses (N/rad) with the fit's quality and provenance."""
    rows_a, rows_b, lhs_a, lhs_b = [], [], [], []
    for log in logs:
        c = log.columns
        if len(c["t"]) < 2 * DERIVATIVE_WINDOW_TICKS:
            continue
        period = log.sample_period_s
        vx, r = c["vx"], c["wz"]
        drdt = savgol_filter(r, DERIVATIVE_WINDOW_TICKS, 2, deriv=1, delta=period)
        keep = vx > MIN_SPEED_M_S
        delta = c["steering_wheel_angle"][keep] / steering_ratio
        v, rr = vx[keep], r[keep]
        vy = c["vy"][keep] + lr_m * rr
        alpha_f = delta - (vy + lf_m * rr) / v
        alpha_r = -(vy - lr_m * rr) / v
        rows_a.append(np.column_stack([alpha_f, alpha_r]))
        lhs_a.append(mass_kg * c["ay"][keep])
        rows_b.append(np.column_stack([lf_m * alpha_f, -lr_m * alpha_r]))
        lhs_b.append(yaw_inertia_kg_m2 * drdt[keep])
    if not rows_a:
        raise ValueError("no log has samples above the identification speed")
    a, b = np.vstack(rows_a), np.vstack(rows_b)
    ya, yb = np.concatenate(lhs_a), np.concatenate(lhs_b)
    sa, sb = np.std(ya), np.std(yb)
    matrix = np.vstack([a / sa, b / sb])
    target = np.concatenate([ya / sa, yb / sb])
    (cf, cr), *_ = np.linalg.lstsq(matrix, target, rcond=None)
    fit_a, fit_b = a @ (cf, cr), b @ (cf, cr)

    def r2(y, f):
        return float(1.0 - np.sum((y - f) ** 2) / np.sum((y - np.mean(y)) ** 2))

    return {"cornering_stiffness_front_n_rad": float(cf), "cornering_stiffness_rear_n_rad": float(cr),
            "lateral_force_r2": r2(ya, fit_a), "yaw_moment_r2": r2(yb, fit_b),
            "lateral_accel_rmse_m_s2": float(np.sqrt(np.mean((ya - fit_a) ** 2)) / mass_kg),
            "samples": int(len(ya)), "logs": len(rows_a),
            "told": {"mass_kg": mass_kg, "yaw_inertia_kg_m2": yaw_inertia_kg_m2, "lf_m": lf_m, "lr_m": lr_m,
                     "steering_ratio": steering_ratio}}
