"""`simcar identify`: the steering actuator fitted from logs, command to measured steering-wheel angle.

Model (one control period T per sample, timing against the ideal actuator, which returns at tick k
the command of tick k - 1): a dead time of d whole ticks plus a remainder f in [0, 1) of a tick,
then a first-order lag and a static gain,

    y(k) = a y(k - 1) + b u_f(k - 1 - d),   u_f(j) = (1 - f) u(j) + f u(j - 1)
    lag tau = -T / ln(a) (a > 0, else no lag),   gain = b / (1 - a)

fitted by least squares over a grid of (d, f) (every log's own samples, none across logs), each
candidate scored by the RMSE of its simulation from the commands alone (output error, the model a
controller would roll forward); the pure-delay fit y(k) = u(k - 1 - d) is scored beside it. The
rate limit is reported where the measured angle's rate sits at a ceiling (its 99.9th percentile
within 5 % of its maximum). `u` is `steering_wheel_angle_cmd` (the command the actuator was sent),
`y` is `steering_wheel_angle` (measured). `resampled` repeats the fit on runs drawn with replacement
(a bootstrap over runs): how far the identified model moves with the runs it happened to be given.
NumPy only.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from simcar.errors import SimcarError
from simcar.logs import Log

COMMAND, MEASURED = "steering_wheel_angle_cmd", "steering_wheel_angle"
MAX_DEAD_TIME_TICKS = 12
"""The grid of whole-tick dead times: 0 to this (0.6 s at 20 Hz)."""
REMAINDERS = (0.0, 0.25, 0.5, 0.75)
"""The grid of sub-tick remainders f, in ticks."""


def blend_remainder(u: np.ndarray, f: float) -> np.ndarray:
    prev = np.concatenate([[u[0]], u[:-1]])
    return (1.0 - f) * u + f * prev


def delayed(x: np.ndarray, n: int) -> np.ndarray:
    """x delayed by n samples, its first value held before the start."""
    return np.concatenate([np.full(n, x[0]), x[:len(x) - n]]) if n else x.copy()


def simulate_model(u: np.ndarray, y0: float, d: int, f: float, a: float, b: float) -> np.ndarray:
    """y(k) of the model from the commands u alone, starting at y0."""
    drive = delayed(blend_remainder(u, f), d + 1)
    y = np.empty(len(u))
    y[0] = y0
    for k in range(1, len(u)):
        y[k] = a * y[k - 1] + b * drive[k]
    return y


def identify(logs: list[Log]) -> dict[str, Any]:
    """The best (d, f, lag, gain) fit, the pure-delay fit and each dead time's best RMSE (rad)."""
    pairs = []
    for lg in logs:
        if COMMAND not in lg.columns or MEASURED not in lg.columns:
            raise SimcarError(f"log {lg.path or ''} has no {COMMAND} / {MEASURED} columns; identify needs the command "
                              "sent and the measured steering-wheel angle")
        u, y = np.asarray(lg[COMMAND], float), np.asarray(lg[MEASURED], float)
        if len(u) > 2 * MAX_DEAD_TIME_TICKS + 2:
            pairs.append((u, y))
    if not pairs:
        raise SimcarError(f"the logs are too short to identify from (each needs more than {2 * MAX_DEAD_TIME_TICKS + 2} "
                          "samples)")
    periods = {round(lg.sample_period_s, 9) for lg in logs}
    if len(periods) != 1:
        raise SimcarError(f"the logs have different sample periods {sorted(periods)}; identify one rate at a time")
    period = periods.pop()
    y_all = np.concatenate([y for _, y in pairs])
    variance = float(np.var(y_all))
    skip = MAX_DEAD_TIME_TICKS + 1
    best, per_dead_time, pure = None, [], None
    for d in range(MAX_DEAD_TIME_TICKS + 1):
        pure_res = np.concatenate([(y - delayed(u, d + 1))[skip:] for u, y in pairs])
        pure_rmse = float(np.sqrt(np.mean(pure_res ** 2)))
        if pure is None or pure_rmse < pure["rmse_rad"]:
            pure = {"dead_time_ticks": d, "dead_time_s": d * period, "rmse_rad": pure_rmse}
        best_d = None
        for f in REMAINDERS:
            rows = [np.column_stack([y[skip - 1:-1], delayed(blend_remainder(u, f), d + 1)[skip:]]) for u, y in pairs]
            target = np.concatenate([y[skip:] for _, y in pairs])
            (a, b), *_ = np.linalg.lstsq(np.vstack(rows), target, rcond=None)
            a = min(max(float(a), 0.0), 0.999)
            sim = np.concatenate([(y - simulate_model(u, y[0], d, f, a, float(b)))[skip:] for u, y in pairs])
            rmse = float(np.sqrt(np.mean(sim ** 2)))
            fit = {"dead_time_ticks": d, "remainder_ticks": f, "dead_time_s": (d + f) * period,
                   "lag_tau_s": -period / math.log(a) if a > 0 else 0.0, "gain": float(b) / (1.0 - a),
                   "rmse_rad": rmse, "a": a, "b": float(b)}
            if best_d is None or rmse < best_d["rmse_rad"]:
                best_d = fit
        per_dead_time.append({"dead_time_ticks": d, "rmse_rad": best_d["rmse_rad"]})
        if best is None or best_d["rmse_rad"] < best["rmse_rad"]:
            best = best_d
    rates = np.concatenate([np.abs(np.diff(y)) / period for _, y in pairs])
    top, p999 = float(rates.max()), float(np.percentile(rates, 99.9))
    best["rate_limit_rad_s"] = top if p999 >= 0.95 * top else None
    best["variance_left"] = best["rmse_rad"] ** 2 / variance if variance > 0 else math.nan
    pure["variance_left"] = pure["rmse_rad"] ** 2 / variance if variance > 0 else math.nan
    return {"period_s": period, "logs": len(pairs), "samples": int(sum(len(y) for _, y in pairs)),
            "fit": best, "pure_delay": pure, "per_dead_time": per_dead_time,
            "max_measured_rate_rad_s": top}


RESAMPLED_KEYS = ("dead_time_s", "lag_tau_s", "gain")
"""The fitted values whose spread over resamples is reported."""


def resampled(logs: list[Log], n: int, seed: int = 0) -> list[dict[str, Any]]:
    """`n` identifications (each as `identify` returns it), each on len(logs) runs drawn with replacement
    from `logs`; deterministic in `seed`."""
    rng = np.random.default_rng(seed)
    return [identify([logs[i] for i in rng.integers(0, len(logs), len(logs))]) for _ in range(n)]


def resampled_spread(results: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """{key: {mean, std}} of RESAMPLED_KEYS over `results`' fits (std: the sample standard deviation)."""
    out = {}
    for key in RESAMPLED_KEYS:
        values = np.array([r["fit"][key] for r in results], float)
        out[key] = {"mean": float(values.mean()), "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0}
    return out


def summary_lines(result: dict[str, Any]) -> list[str]:
    """The fits as text, one line each."""
    f, p = result["fit"], result["pure_delay"]
    rate = f"{f['rate_limit_rad_s']:.2f} rad/s" if f["rate_limit_rad_s"] is not None else \
        f"none seen (max measured rate {result['max_measured_rate_rad_s']:.2f} rad/s)"
    return [f"{result['logs']} logs, {result['samples']} samples at {result['period_s']:g} s",
            f"dead time + lag + gain: dead time {f['dead_time_ticks']} ticks + {f['remainder_ticks']:g} tick "
            f"({f['dead_time_s']:.3f} s), lag {f['lag_tau_s']:.3f} s, gain {f['gain']:.3f}: RMSE {f['rmse_rad']:.4f} rad, "
            f"{100 * f['variance_left']:.2f} % of the variance left",
            f"pure delay: {p['dead_time_ticks']} ticks ({p['dead_time_s']:.3f} s): RMSE {p['rmse_rad']:.4f} rad, "
            f"{100 * p['variance_left']:.2f} % of the variance left",
            f"rate limit: {rate}"] + _car_lines(result) + _spread_lines(result)


def _car_lines(result: dict[str, Any]) -> list[str]:
    car = result.get("car")
    if car is None:
        return []
    return [f"car: cornering stiffness front {car['cornering_stiffness_front_n_rad']:.4g} N/rad, rear "
            f"{car['cornering_stiffness_rear_n_rad']:.4g} N/rad (R^2 {car['lateral_force_r2']:.3f} lateral force, "
            f"{car['yaw_moment_r2']:.3f} yaw moment; {car['samples']} samples)"]


def _spread_lines(result: dict[str, Any]) -> list[str]:
    spread = result.get("resampled_spread")
    if not spread:
        return []
    n = len(result["resampled"])
    return [f"over {n} resamples of the runs (std): dead time {spread['dead_time_s']['std']:.3f} s, "
            f"lag {spread['lag_tau_s']['std']:.3f} s, gain {spread['gain']['std']:.4f}"]


def mpc_values(result: dict[str, Any]) -> dict[str, float]:
    """The `[mpc]` keys that tell the MPC this actuator (the dead time in whole ticks, remainder rounded)."""
    f = result["fit"]
    values = {"actuator_dead_time_s": round(f["dead_time_ticks"] + f["remainder_ticks"]) * result["period_s"],
              "actuator_lag_tau_s": f["lag_tau_s"], "actuator_gain": f["gain"]}
    if "car" in result:   # the car's fit beside the actuator's (simcar.learn.car_id)
        values.update({f"model_{k}": result["car"][k] for k in ("cornering_stiffness_front_n_rad",
                                                                 "cornering_stiffness_rear_n_rad")})
    return values


def read_identified(path: str, option: str) -> dict[str, Any]:
    """The identification in `path` (an actuator.json of simcar identify); SimcarError naming `option` where
    it is not one."""
    try:
        result = json.loads(Path(path).read_text())
        result["fit"]["dead_time_ticks"], result["fit"]["lag_tau_s"], result["period_s"]
    except (OSError, ValueError, KeyError, TypeError):
        raise SimcarError(f"{option} {path} is not an actuator.json written by simcar identify; run `simcar "
                          "identify LOGS --out actuator.json` first") from None
    return result


def mpc_config_lines(result: dict[str, Any]) -> list[str]:
    """`mpc_values` as the lines of a --config file."""
    return ["[mpc]", *(f"{k} = {v:.6g}" for k, v in mpc_values(result).items())]
