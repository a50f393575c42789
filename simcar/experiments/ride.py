"""Ride checks measured from outside: vertical and high-frequency lateral motion on a road with
height, tyre loads, the roll gradient on the skidpad, a sideways kick at a standstill and steering
while parked (tools/ride_checks.py tables them for the rigid and the raycast car; tests assert them).

All in SI units; a control tick is `[control] control_period_s` (0.05 s by default).
"""
from __future__ import annotations

import numpy as np
import pybullet as p

from simcar.config import SimConfig
from simcar.constants import GRAVITY_M_S2
from simcar.experiments.skidpad import STEADY_FRACTION
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.tracks import load_track
from simcar.sim import simulate

TRIM_S = 1.0
"""Road rides leave out the first and the last second (the car set down, the car running off the road's end)."""
KICK_M_S = 0.5
"""The sideways kick at a standstill (m/s)."""
KICK_SETTLED_M_S = 0.05
"""The kick has died out once the sideways speed stays below this (m/s)."""


def road_ride(cfg: SimConfig, track: str, kmh: float) -> dict:
    """One run of `track` at `kmh` with the default tracker: vertical specific force std (m/s^2), lateral
    acceleration above ~1 Hz (std of a_y less its 1 s moving mean), front-left load std / mean, the lowest
    tyre load (N) and the ticks with a wheel unloaded, over the run less TRIM_S at each end."""
    holder, loads = {}, []

    def factory(t, c, v0):
        holder["plant"] = PyBulletPlant(t, c, v0)
        return holder["plant"]

    run = simulate(load_track(track), cfg, speed_override_m_s=kmh / 3.6, plant_factory=factory,
                   on_tick=lambda row: loads.append(list(holder["plant"].vehicle.normal_loads_n)))
    c, lo = run.columns, np.array(loads)
    keep = (c["t"] > TRIM_S) & (c["t"] < c["t"][-1] - TRIM_S)
    period = cfg.control.control_period_s
    k = int(round(1.0 / period))
    ay = c["ay"]
    hf = ay - np.convolve(ay, np.ones(k) / k, mode="same")
    return {"status": run.status, "vertical_std_m_s2": float(np.std(c["az"][keep])),
            "lateral_hf_std_m_s2": float(np.std(hf[keep])),
            "front_load_std_over_mean": float(np.std(lo[keep, 0]) / np.mean(lo[keep, 0])),
            "min_load_n": float(lo[keep].min()), "ticks_with_a_wheel_unloaded": int((lo[keep].min(axis=1) <= 0).sum()),
            "max_lateral_error_m": run.metrics["max_abs_lateral_error"]}


def roll_gradient_deg_per_g(cfg: SimConfig, kmh: float = 30.0) -> float:
    """Mean body roll per mean lateral acceleration (deg/g) over the steady part of the skidpad at `kmh`."""
    run = simulate(load_track("skidpad"), cfg, speed_override_m_s=kmh / 3.6, label="skidpad")
    c = run.columns
    n = len(c["t"])
    steady = slice(int(STEADY_FRACTION[0] * n), int(STEADY_FRACTION[1] * n))
    return float(abs(np.degrees(np.mean(c["roll"][steady])) / (np.mean(c["ay"][steady]) / GRAVITY_M_S2)))


def standstill_kick(cfg: SimConfig) -> dict:
    """Braked at a standstill, the body pushed sideways at KICK_M_S: the time until its sideways speed
    stays below KICK_SETTLED_M_S (s) and the speed's sign reversals in 3 s."""
    period = cfg.control.control_period_s
    ticks = int(round(1.0 / period))
    with PyBulletPlant(load_track("rfs_straight"), cfg, 0.0) as car:
        for _ in range(ticks):
            car.apply_drive(0.0, 1.0, 0.0)
            car.step()
        st = car.read_state()
        side = np.array(st.rotation).reshape(3, 3)[:, 1] * KICK_M_S
        lin, _ = p.getBaseVelocity(car.vehicle.body, physicsClientId=car.client)
        p.resetBaseVelocity(car.vehicle.body, (lin[0] + side[0], lin[1] + side[1], lin[2]),
                            physicsClientId=car.client)
        vy = []
        for _ in range(3 * ticks):
            car.apply_drive(0.0, 1.0, 0.0)
            car.step()
            vy.append(car.read_state().velocity_m_s[1])
    vy = np.array(vy)
    moving = np.nonzero(np.abs(vy) >= KICK_SETTLED_M_S)[0]
    settle = (moving[-1] + 1) * period if moving.size else 0.0
    signs = np.sign(vy[np.abs(vy) > 1e-3])
    return {"settle_s": float(settle), "reversals": int(np.sum(signs[1:] != signs[:-1]))}


def parked_steer(cfg: SimConfig) -> dict:
    """Braked at a standstill, the EPS reference ramped 0 -> 3 rad over 1 s and held 1 s: the peak EPS
    torque demand (N m) and the column's final angle (rad). Needs the EPS."""
    period = cfg.control.control_period_s
    with PyBulletPlant(load_track("rfs_straight"), cfg, 0.0) as car:
        peak = 0.0
        for k in range(int(round(2.0 / period))):
            ref = min(k * period, 1.0) * 3.0
            car.apply_steering(ref, period)
            car.apply_drive(0.0, 1.0, 0.0)
            car.step()
            peak = max(peak, abs(car.eps.torque_nm))
        return {"peak_demand_nm": float(peak), "final_angle_rad": float(car.eps.angle_rad)}
