"""Scores: path-tracking metrics of a run, and the paper's prediction scores.

Pure NumPy. Tracking metrics follow the paper: max |lateral error| (path
tracking error) and steering oscillation, here the RMS steering-wheel rate.
Prediction scores are eq. (6) CC (Pearson), eq. (7) CE (Nash-Sutcliffe),
RMSE and MATLAB's fit % (`compare`): `100 (1 - |y - yhat| / |y - mean(y)|)`.
"""
from __future__ import annotations

import numpy as np


def max_abs(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))) if x.size else float("nan")


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def steering_oscillation(swa_rad: np.ndarray, period_s: float) -> float:
    """RMS steering-wheel rate (rad/s) of a sampled steering-wheel angle."""
    swa = np.asarray(swa_rad, dtype=float)
    if swa.size < 2:
        return float("nan")
    return rms(np.diff(swa) / period_s)


def tracking_metrics(lateral_error_m: np.ndarray, swa_rad: np.ndarray, period_s: float) -> dict[str, float]:
    """The per-run figures `drive` prints."""
    return {
        "max_abs_lateral_error": max_abs(lateral_error_m),
        "rms_lateral_error": rms(lateral_error_m),
        "steering_oscillation": steering_oscillation(swa_rad, period_s),
    }


def cc(measured: np.ndarray, predicted: np.ndarray) -> float:
    """Correlation coefficient, eq. (6)."""
    y, p = np.asarray(measured, float), np.asarray(predicted, float)
    dy, dp = y - y.mean(), p - p.mean()
    denom = np.sqrt(np.sum(dp * dp)) * np.sqrt(np.sum(dy * dy))
    return float(np.sum(dy * dp) / denom) if denom > 0 else float("nan")


def ce(measured: np.ndarray, predicted: np.ndarray) -> float:
    """Coefficient of efficiency (Nash-Sutcliffe), eq. (7)."""
    y, p = np.asarray(measured, float), np.asarray(predicted, float)
    ss = np.sum((y - y.mean()) ** 2)
    return float(1.0 - np.sum((p - y) ** 2) / ss) if ss > 0 else float("nan")


def rmse(measured: np.ndarray, predicted: np.ndarray) -> float:
    return rms(np.asarray(predicted, float) - np.asarray(measured, float))


def fit_percent(measured: np.ndarray, predicted: np.ndarray) -> float:
    """MATLAB-style normalised fit, in percent."""
    y, p = np.asarray(measured, float), np.asarray(predicted, float)
    denom = np.linalg.norm(y - y.mean())
    return float(100.0 * (1.0 - np.linalg.norm(y - p) / denom)) if denom > 0 else float("nan")


def prediction_scores(measured: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    return {"cc": cc(measured, predicted), "ce": ce(measured, predicted),
            "rmse": rmse(measured, predicted), "fit": fit_percent(measured, predicted)}


def change_percent(baseline: float, value: float) -> float:
    """Relative change against the baseline, in percent (negative = lower)."""
    return float(100.0 * (value - baseline) / baseline) if baseline else float("nan")


def gap_closure(baseline: float, compensated: float, no_delay: float) -> float:
    """(baseline - compensated) / (baseline - no_delay): 1 closes the whole gap delay opened."""
    gap = baseline - no_delay
    return float((baseline - compensated) / gap) if gap else float("nan")
