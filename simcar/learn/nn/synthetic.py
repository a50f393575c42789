"""Synthetic drive logs for tests and benchmarks: a steering command through a
known dead time, first-order lag and noise, with every required column."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from simcar.logs import REQUIRED_COLUMNS, Log, write_log


def synth_columns(n_rows: int = 800, seed: int = 0, delay_ticks: int = 4, period_s: float = 0.05,
                  lag_tau_s: float = 0.03, curve_amplitude_rad: float = 3.0) -> dict[str, np.ndarray]:
    """Columns of one synthetic run: straights with small corrections, smooth curves, delayed actuator."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_rows) * period_s
    nominal = 0.06 * np.sin(0.9 * t + rng.uniform(0, 6)) + 0.03 * np.sin(2.3 * t)
    centres = np.arange(6.0, t[-1], 14.0) + rng.uniform(-1, 1, size=len(np.arange(6.0, t[-1], 14.0)))
    for c in centres:
        width = rng.uniform(2.5, 4.0)
        sign = rng.choice([-1.0, 1.0])
        bump = np.where(np.abs(t - c) < width, np.cos(np.pi * (t - c) / (2 * width)) ** 2, 0.0)
        nominal = nominal + sign * curve_amplitude_rad * rng.uniform(0.5, 1.0) * bump
    shifted = np.concatenate([np.zeros(delay_ticks), nominal[:n_rows - delay_ticks]])
    alpha = 1.0 - np.exp(-period_s / lag_tau_s)
    swa_true = np.empty(n_rows)
    state = 0.0
    for k in range(n_rows):
        state += alpha * (shifted[k] - state)
        swa_true[k] = state
    disturbance = np.convolve(rng.normal(0, 0.004, n_rows), np.ones(10) / 10, mode="same")
    swa = swa_true + disturbance + rng.normal(0, 0.004, n_rows)
    vx = 7.0 + 1.0 * np.sin(0.05 * t) - 0.3 * np.abs(nominal)
    delta = swa / 14.8
    wz = vx * np.tan(delta) / 2.85
    cols = {name: np.zeros(n_rows) for name in REQUIRED_COLUMNS}
    cols.update({
        "t": t, "vx": vx, "wz": wz + rng.normal(0, 0.002, n_rows), "ay": vx * wz,
        "ax": np.gradient(vx, period_s), "az": 9.81 + rng.normal(0, 0.05, n_rows),
        "vy": rng.normal(0, 0.01, n_rows), "qw": np.ones(n_rows),
        "steering_wheel_angle_cmd_nominal": nominal, "steering_wheel_angle_cmd": nominal.copy(),
        "steering_wheel_angle": swa,
        "steering_wheel_torque": 0.4 * swa + 0.02 * vx * delta + rng.normal(0, 0.01, n_rows),
        "wheel_speed_fl": vx / 0.33 * (1 - 0.27 * wz / np.maximum(vx, 0.1)),
        "wheel_speed_fr": vx / 0.33 * (1 + 0.27 * wz / np.maximum(vx, 0.1)),
        "wheel_speed_rl": vx / 0.33, "wheel_speed_rr": vx / 0.33,
        "turning_radius": np.clip(2.85 / np.where(np.abs(delta) < 1e-4, 1e-4, np.tan(delta)), -1e3, 1e3),
        "v_des": vx, "yaw_rate_des": vx * np.tan(nominal / 14.8) / 2.85,
        "path_curvature_preview": np.tan(np.concatenate([nominal[10:], np.repeat(nominal[-1], 10)]) / 14.8) / 2.85,
        "x": np.cumsum(vx) * period_s,
    })
    return cols


def synth_meta(seed: int = 0, delay_ticks: int = 4, period_s: float = 0.05, track: str = "synthetic") -> dict:
    return {"control_period_s": period_s, "track": track, "seed": seed,
            "config": {"actuator": {"dead_time_s": delay_ticks * period_s, "lag_tau_s": 0.03}}}


def write_synth_logs(folder: Path, n_logs: int = 2, n_rows: int = 800, delay_ticks: int = 4,
                     period_s: float = 0.05) -> list[Path]:
    """Write `n_logs` synthetic runs into `folder` and return their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    return [write_log(folder / f"run_{i:02d}.parquet",
                      synth_columns(n_rows, seed=i, delay_ticks=delay_ticks, period_s=period_s),
                      synth_meta(seed=i, delay_ticks=delay_ticks, period_s=period_s))
            for i in range(n_logs)]


def synth_logs(n_logs: int = 2, n_rows: int = 800, delay_ticks: int = 4) -> list[Log]:
    """In-memory synthetic logs (no files)."""
    return [Log(synth_columns(n_rows, seed=i, delay_ticks=delay_ticks), synth_meta(seed=i, delay_ticks=delay_ticks),
                Path(f"synthetic_{i:02d}.parquet")) for i in range(n_logs)]
