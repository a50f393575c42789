"""Online adaptation of a learned predictor: a linear correction of its prediction, fitted while the car
drives, for the car it is driving rather than the one it was trained on.

`PredictionCorrection` holds ê' = gain * ê + bias. Each control tick (20 Hz) it is given the prediction
made a horizon ago, ê(t - h), and what then happened, the outcome e(t) + u(t - h) (the error the
uncompensated loop would have had, as the compensator's monitor reads it), and updates (gain, bias) by
recursive least squares with exponential forgetting (memory `memory_s`). Guards:

- excitation: an update is made only while the predictions' running mean square (same memory) is above
  `min_excitation_rad`^2, so straight road, where ê is noise, never drags the fit;
- bounds: gain within `gain_bounds`, |bias| at most `max_bias_rad`;
- authority: the correction is applied only while its running mean-square error on the pairs it had not
  yet seen is below (1 - `margin`) times the uncorrected prediction's; otherwise ê passes unchanged.
Units: radians of steering-wheel angle. `ForgettingLeastSquares` is the bounded RLS both this correction and
the MPC's model fits (simcar.control.model_adaptation) run on.
"""
from __future__ import annotations

import math

import numpy as np


class ForgettingLeastSquares:
    """theta by recursive least squares with exponential forgetting `forget` per update, clipped to
    [lower, upper] after each update; `error` is the a-priori error y - phi theta."""

    def __init__(self, theta: np.ndarray, forget: float, lower: np.ndarray, upper: np.ndarray,
                 prior_variance: float) -> None:
        self.theta0 = np.asarray(theta, float)
        self.forget, self.lower, self.upper = forget, np.asarray(lower, float), np.asarray(upper, float)
        self.prior_variance = prior_variance
        self.reset()

    def reset(self) -> None:
        self.theta = self.theta0.copy()
        self.p = np.eye(len(self.theta0)) * self.prior_variance
        self.updates = 0

    def update(self, phi: np.ndarray, error: float, forget: float | None = None) -> None:
        lam = self.forget if forget is None else forget
        p_phi = self.p @ phi
        k = p_phi / (lam + phi @ p_phi)
        self.theta = np.clip(self.theta + k * error, self.lower, self.upper)
        self.p = (self.p - np.outer(k, p_phi)) / lam
        self.updates += 1


class PredictionCorrection:
    """ê' = gain ê + bias by RLS with forgetting from (ê(t - h), outcome(t)) pairs, behind its guards."""

    def __init__(self, period_s: float, memory_s: float = 10.0, gain_bounds: tuple[float, float] = (0.5, 1.5),
                 max_bias_rad: float = 0.05, min_excitation_rad: float = 0.03, margin: float = 0.1,
                 prior_variance: float = 1.0) -> None:
        self.forget = math.exp(-period_s / memory_s)
        self.min_excitation_rad = min_excitation_rad
        self.margin = margin
        self._rls = ForgettingLeastSquares(np.array([1.0, 0.0]), self.forget, np.array([gain_bounds[0], -max_bias_rad]),
                                           np.array([gain_bounds[1], max_bias_rad]), prior_variance)
        self.reset()

    def reset(self) -> None:
        self._rls.reset()
        self.gain, self.bias = 1.0, 0.0
        self._excitation = 0.0
        self._ms_raw = self._ms_corrected = 0.0

    @property
    def updates(self) -> int:
        return self._rls.updates

    @property
    def active(self) -> bool:
        """True while the correction is trusted (excited, and more accurate than the raw prediction)."""
        return (self.updates > 0 and self._excitation >= self.min_excitation_rad ** 2
                and self._ms_corrected < (1.0 - self.margin) * self._ms_raw)

    def apply(self, e_hat_rad: float) -> float:
        """The prediction to use this tick."""
        return self.gain * e_hat_rad + self.bias if self.active and math.isfinite(e_hat_rad) else e_hat_rad

    def update(self, e_pred_rad: float, outcome_rad: float) -> None:
        """Fold in the prediction made a horizon ago and what happened since."""
        if not (math.isfinite(e_pred_rad) and math.isfinite(outcome_rad)):
            return
        lam = self.forget
        raw = outcome_rad - e_pred_rad
        corrected = outcome_rad - (self.gain * e_pred_rad + self.bias)   # before this pair updates the fit
        self._ms_raw = lam * self._ms_raw + (1.0 - lam) * raw * raw
        self._ms_corrected = lam * self._ms_corrected + (1.0 - lam) * corrected * corrected
        self._excitation = lam * self._excitation + (1.0 - lam) * e_pred_rad * e_pred_rad
        if self._excitation < self.min_excitation_rad ** 2:
            return
        self._rls.update(np.array([e_pred_rad, 1.0]), corrected)
        self.gain, self.bias = (float(x) for x in self._rls.theta)
