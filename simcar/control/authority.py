"""How much say a learned term gets this tick: a factor in [0, 1] that falls when the ensemble's
members disagree, when the inputs leave their training range, or (`AccuracyGuard`) when the learned
correction has not beaten the model it corrects on the recent past; followed through a first-order
lag so that it never steps a command.

Timing: `update` is called once per control tick, after the predictor's `step` of that tick; the
factor it returns moves towards this tick's target by 1 - exp(-period / time_constant).
Units: spreads in rad (the predictor's `last_spread_rad`, the members' standard deviation), range
excess in training standard deviations (its `last_range_excess`).
"""
from __future__ import annotations

import math
from collections import deque


class Authority:
    """Full authority up to `spread_full_rad`, none from `spread_zero_rad` (linear between; 0 turns the
    spread test off); times 1 - excess / `range_margin_std` (0 turns the range test off)."""

    def __init__(self, spread_full_rad: float, spread_zero_rad: float, range_margin_std: float,
                 time_constant_s: float, period_s: float) -> None:
        self.spread_full_rad, self.spread_zero_rad = float(spread_full_rad), float(spread_zero_rad)
        self.range_margin_std = float(range_margin_std)
        self._keep = math.exp(-period_s / time_constant_s) if time_constant_s > 0 else 0.0
        self.reset()

    def reset(self) -> None:
        self.factor = 1.0
        self.last_spread_rad = math.nan

    def target(self, predictor) -> float:
        """The factor this tick's spread and input range call for, in [0, 1]."""
        target = 1.0
        spread = float(getattr(predictor, "last_spread_rad", math.nan))
        self.last_spread_rad = spread
        if self.spread_zero_rad > 0 and math.isfinite(spread):
            span = self.spread_zero_rad - self.spread_full_rad
            target = min(max((self.spread_zero_rad - spread) / span, 0.0), 1.0)
        if self.range_margin_std > 0:
            excess = float(getattr(predictor, "last_range_excess", 0.0))
            if excess > 0:
                target *= max(1.0 - excess / self.range_margin_std, 0.0)
        return target

    def update(self, predictor, other_target: float = 1.0) -> float:
        """This tick's factor: the previous one moved towards `target(predictor)` times `other_target`
        (another guard's, in [0, 1]) through the lag."""
        self.factor = self._keep * self.factor + (1.0 - self._keep) * self.target(predictor) * other_target
        return self.factor


class AccuracyGuard:
    """Whether a learned correction of a model's h-tick prediction has beaten the model lately.

    Each tick, `observe` the measured value and then `record` this tick's model prediction of the value
    h ticks ahead and the learned error of it (prediction minus truth, NaN: none). The prediction made h
    ticks ago is scored against the measurement: squared errors of the model alone and of the model less
    the learned error, each an exponentially weighted mean over `time_constant_s`. `target()` is 1 where
    the learned one is smaller by at least `margin` (a share, 0.1: 10 %), 0 where it is not smaller, linear
    between; 1 before any prediction has been scored. Units: those of the value (rad here).
    """

    def __init__(self, horizon_ticks: int, time_constant_s: float, margin: float, period_s: float) -> None:
        self.horizon_ticks, self.margin = int(horizon_ticks), float(margin)
        self._keep = math.exp(-period_s / time_constant_s)
        self.reset()

    def reset(self) -> None:
        self._past: deque[tuple[float, float]] = deque(maxlen=self.horizon_ticks)
        self.mse_model = self.mse_learned = 0.0

    def observe(self, measured: float) -> None:
        if len(self._past) < self.horizon_ticks:
            return
        predicted, learned_error = self._past[0]
        if math.isfinite(learned_error) and math.isfinite(predicted) and math.isfinite(measured):
            err_model = predicted - measured
            err_learned = err_model - learned_error
            keep = self._keep
            self.mse_model = keep * self.mse_model + (1.0 - keep) * err_model * err_model
            self.mse_learned = keep * self.mse_learned + (1.0 - keep) * err_learned * err_learned

    def record(self, predicted: float, learned_error: float) -> None:
        self._past.append((predicted, learned_error))

    def target(self) -> float:
        if self.mse_model <= 0.0:
            return 1.0
        return min(max((1.0 - self.mse_learned / self.mse_model) / self.margin, 0.0), 1.0)
