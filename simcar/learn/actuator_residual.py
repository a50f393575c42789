"""A learned model of what the identified linear actuator model gets wrong, for the MPC to use.

The identified model (simcar.learn.actuator_id: dead time, first-order lag, gain) predicts the
measured steering-wheel angle h ticks ahead from the measured angle now and the commands already
sent, ŷ(t + h | t); the real EPS gives way under the tyres' aligning moment, sticks on its
Coulomb friction and saturates its speed, which no linear model knows. An ensemble of the project's
nets (trained by simcar.learn.nn.train on derived logs) learns the linear model's error
e_lin(t + h) = ŷ(t + h | t) - y(t + h) from what loads the column (RESIDUAL_FEATURES). With
h = the dead time the MPC is told, the MPC subtracts the predicted e_lin from the road-wheel angle
it has rolled through the pipeline: a learned residual on a nominal model, linearised as a constant
over the horizon (as Autoware's smart_mpc_trajectory_follower learns residuals on its nominal model).
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from simcar.errors import SimcarError
from simcar.learn.actuator_id import COMMAND, MEASURED, blend_remainder, delayed
from simcar.logs import Log

RESIDUAL_FEATURES = ("steering_wheel_angle", "steering_wheel_torque", "vx", "wz", "ay")
"""What loads the column, all known at the tick the MPC decides: the measured angle (its taps: the
column's recent motion), the EPS's torque demand, speed, yaw rate and lateral acceleration."""
NOMINAL = "steering_wheel_angle_cmd_nominal"
COMPENSATION = "compensation"


def horizon_of(fit: dict[str, Any]) -> int:
    """The residual's horizon: the fit's dead time in whole ticks (what the MPC is told); 0 when the fit
    has (next to) no dead time, and then there is no pipeline for a residual to correct."""
    return int(round(fit["dead_time_ticks"] + fit["remainder_ticks"]))


def linear_prediction(u: np.ndarray, y: np.ndarray, fit: dict[str, Any], h: int) -> np.ndarray:
    """ŷ(k | k - h) for every row k >= h (rows before h: the measured angle): the identified model run
    h steps from the measured angle at k - h with the commands sent up to then."""
    a, b, d, f = fit["a"], fit["b"], int(fit["dead_time_ticks"]), float(fit["remainder_ticks"])
    if h > d + 1:
        raise SimcarError(f"a {h}-tick prediction needs commands not yet sent (dead time {d} ticks)")
    drive = delayed(blend_remainder(u, f), d + 1)     # drive[k]: what moves y from k - 1 to k
    out = y.astype(float).copy()
    pred = y[:len(y) - h].astype(float)
    for j in range(1, h + 1):
        pred = a * pred + b * drive[j:len(y) - h + j]
    out[h:] = pred
    return out


def residual_logs(logs: list[Log], fit: dict[str, Any], h: int) -> list[Log]:
    """Copies of `logs` whose nominal command is ŷ(t | t - h) and compensation zero, so that the
    trainer's target `nominal - measured` at t + h is the linear model's error e_lin(t + h)."""
    out = []
    for lg in logs:
        cols = dict(lg.columns)
        cols[NOMINAL] = linear_prediction(np.asarray(cols[COMMAND], float), np.asarray(cols[MEASURED], float), fit, h)
        cols[COMPENSATION] = np.zeros(len(lg))
        out.append(dataclasses.replace(lg, columns=cols))
    return out


def multi_step_rmse(logs: list[Log], fit: dict[str, Any], steps: int) -> list[float]:
    """The identified model's RMSE (rad) of ŷ(t + h | t) for h = 1..steps over `logs`."""
    out = []
    for h in range(1, steps + 1):
        err = np.concatenate([(linear_prediction(lg[COMMAND], lg[MEASURED], fit, h) - lg[MEASURED])[h:]
                              for lg in logs])
        out.append(float(np.sqrt(np.mean(err ** 2))))
    return out
