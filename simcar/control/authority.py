"""How much say a learned term gets this tick: a factor in [0, 1] that falls when the ensemble's
members disagree or the inputs leave their training range, followed through a first-order lag so
that it never steps a command.

Timing: `update` is called once per control tick, after the predictor's `step` of that tick; the
factor it returns moves towards this tick's target by 1 - exp(-period / time_constant).
Units: spreads in rad (the predictor's `last_spread_rad`, the members' standard deviation), range
excess in training standard deviations (its `last_range_excess`).
"""
from __future__ import annotations

import math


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

    def update(self, predictor) -> float:
        """This tick's factor: the previous one moved towards `target(predictor)` through the lag."""
        self.factor = self._keep * self.factor + (1.0 - self._keep) * self.target(predictor)
        return self.factor
