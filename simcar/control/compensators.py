"""The two things that can sit in the simulation's compensator hook.

- `LearnedCompensator`: the paper's method. A trained ensemble predicts the
  future steering error e(t + tau) from its own ring buffer of taps; the eq. (5)
  PI/PD stage turns the prediction into a feedforward term added to the
  nominal command. Any model fault, and any stretch where the predictions stop
  matching what happens, gives zero compensation and is counted.
- `KnownDelayCompensator`: the model-based reference that is told the true dead
  time. Like Autoware's MPC it predicts the car's state over the dead time with
  a kinematic bicycle driven by the commands already in the actuator's
  pipeline, and sends now what the tracker would command at that future state.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Protocol

from simcar.control.feedforward import FeedforwardCompensator
from simcar.config import SimConfig
from simcar.control.drive_by_wire import DbwSteering
from simcar.control.tracker import PreviewTracker
from simcar.plant.tracks import Track


class CommandCompensator(Protocol):
    """What sits between the nominal command and the actuator."""

    name: str

    def reset(self) -> None: ...

    def compensate(self, row: dict[str, float]) -> tuple[float, float]:
        """(compensation_rad, predicted_error_rad) for this tick; row holds this tick's log values."""


class LearnedCompensator:
    """Predictor (e.g. `simcar.learn.nn.infer.OnlinePredictor`) + eq. (5) stage, behind two guards.

    - A model fault (the predictor raises) or a NaN, inf or out-of-range prediction gives zero
      compensation for that tick and is counted.
    - A prediction monitor checks each prediction against what happened `horizon` ticks later.
      The model predicts the error of the uncompensated loop; the compensation sent back then
      has already removed its share, so the outcome is `e(t) + u(t - h)`. While the smoothed
      RMS residual `ê(t - h) - (e(t) + u(t - h))` exceeds `max_prediction_residual_rad` (a
      biased or mismatched model, or an actuator that does not do what it is told), the
      compensation is zero and each such tick is counted; it resumes, through the stage's rate
      limit, once the residual falls below half the bound.

    Do no harm: before the stage the prediction passes a first-order low-pass
    (`prediction_filter_time_constant_s`: the tick-to-tick jitter of ê, which the actuator's random
    part makes unpredictable, would otherwise become steering rate) and a soft deadband
    (`prediction_deadband_rad`, the size of that random part): where the delay costs almost
    nothing the compensator stays out of the way.

    Authority: the stage's output is multiplied by a factor in [0, 1] (`authority`) that falls
    when the ensemble's members disagree (spread between `spread_full_authority_rad` and
    `spread_zero_authority_rad`) or this tick's features leave their training range (by up to
    `range_margin_std` training standard deviations); the factor follows that target through a
    first-order lag (`authority_time_constant_s`), so it never steps the command.
    """

    name = "learned"

    def __init__(self, predictor, cfg: SimConfig) -> None:
        self.predictor = predictor
        self.stage = FeedforwardCompensator(cfg.compensator, cfg.control.control_period_s)
        self.horizon_ticks = int(predictor.horizon_ticks)
        self._max_residual_rad = float(cfg.compensator.max_prediction_residual_rad)
        self._max_prediction_rad = float(cfg.compensator.max_abs_prediction_rad)
        self._residual_keep = math.exp(-cfg.control.control_period_s / cfg.compensator.residual_time_constant_s)
        c = cfg.compensator
        self._spread_full, self._spread_zero = float(c.spread_full_authority_rad), float(c.spread_zero_authority_rad)
        self._range_margin = float(c.range_margin_std)
        tau = float(c.authority_time_constant_s)
        self._authority_keep = math.exp(-cfg.control.control_period_s / tau) if tau > 0 else 0.0
        tau = float(c.prediction_filter_time_constant_s)
        self._filter_keep = math.exp(-cfg.control.control_period_s / tau) if tau > 0 else 0.0
        self._deadband_rad = float(c.prediction_deadband_rad)
        self.reset()

    def reset(self) -> None:
        self.predictor.reset()
        self.stage.reset()
        self.model_faults = 0
        self.monitor_faults = 0
        self.warmup_ticks = 0
        self._predicting = False
        self._sent: deque[tuple[float, float]] = deque(maxlen=self.horizon_ticks)   # (ê, u) of past ticks
        self.residual_rms_rad = 0.0
        self.tripped = False
        self.authority = 1.0
        self.last_spread_rad = math.nan
        self._e_filtered = math.nan

    def authority_target(self) -> float:
        """The authority factor this tick's spread and input range call for, in [0, 1]."""
        target = 1.0
        spread = float(getattr(self.predictor, "last_spread_rad", math.nan))
        self.last_spread_rad = spread
        if self._spread_zero > 0 and math.isfinite(spread):
            target = min(max((self._spread_zero - spread) / (self._spread_zero - self._spread_full), 0.0), 1.0)
        excess = float(getattr(self.predictor, "last_range_excess", 0.0))
        if self._range_margin > 0 and excess > 0:
            target *= max(1.0 - excess / self._range_margin, 0.0)
        return target

    def _monitor(self, row: dict[str, float]) -> bool:
        """Fold in the residual of the prediction made `horizon` ticks ago; True while tripped."""
        if len(self._sent) == self.horizon_ticks:
            e_old, u_old = self._sent[0]
            residual = e_old - (row["steering_wheel_angle_cmd_nominal"] - row["steering_wheel_angle"] + u_old)
            if math.isfinite(residual):
                keep = self._residual_keep
                self.residual_rms_rad = math.sqrt(keep * self.residual_rms_rad ** 2 + (1 - keep) * residual ** 2)
        if self.residual_rms_rad > self._max_residual_rad:
            self.tripped = True
        elif self.residual_rms_rad < 0.5 * self._max_residual_rad:
            self.tripped = False
        return self.tripped

    def compensate(self, row: dict[str, float]) -> tuple[float, float]:
        tripped = self._monitor(row)
        try:
            e_hat = float(self.predictor.step(row))
        except Exception:   # a broken model must never take the car down with it
            self.model_faults += 1
            self.stage.restart()
            self._e_filtered = math.nan
            self._sent.append((math.nan, 0.0))
            return 0.0, math.nan
        if math.isnan(e_hat) and not self._predicting:
            self.warmup_ticks += 1   # taps still filling: no prediction yet, not a fault
            self._sent.append((math.nan, 0.0))
            return 0.0, e_hat
        self._predicting = True
        if tripped:
            self.monitor_faults += 1
            self.stage.restart()
            self._e_filtered = math.nan
            u = 0.0
        else:
            u = self.stage.step(self._filtered(e_hat), row["yaw_rate_des"])
        keep = self._authority_keep
        self.authority = keep * self.authority + (1.0 - keep) * self.authority_target()
        u *= self.authority
        self._sent.append((e_hat if abs(e_hat) <= self._max_prediction_rad else math.nan, u))   # only sane ones
        return u, e_hat

    def _filtered(self, e_hat: float) -> float:
        """The prediction through the first-order low-pass and the soft deadband. A prediction the
        stage's guard rejects (NaN, inf, too large) passes unchanged and restarts the filter."""
        if not (math.isfinite(e_hat) and abs(e_hat) <= self._max_prediction_rad):
            self._e_filtered = math.nan
            return e_hat
        if not math.isfinite(self._e_filtered):
            self._e_filtered = e_hat
        else:
            self._e_filtered = self._filter_keep * self._e_filtered + (1.0 - self._filter_keep) * e_hat
        e = self._e_filtered
        return math.copysign(max(abs(e) - self._deadband_rad, 0.0), e)

    @property
    def faults(self) -> int:
        return self.stage.faults + self.model_faults + self.monitor_faults


class KnownDelayCompensator:
    """Send now the nominal command for the state the car will be in after the dead time."""

    name = "known_delay"

    def __init__(self, track: Track, cfg: SimConfig, speed_override_m_s: float | None = None,
                 speed_scale: float = 1.0) -> None:
        self.cfg = cfg
        self.period_s = cfg.control.control_period_s
        self.delay_ticks = 0 if cfg.actuator.ideal else int(round(cfg.actuator.dead_time_s / self.period_s))
        self.track = track
        self.tracker = PreviewTracker(track, cfg.control, speed_override_m_s, speed_scale)
        self.dbw = DbwSteering(cfg.vehicle, cfg.control)
        self.sent: deque[float] = deque(maxlen=max(self.delay_ticks, 1))
        self.faults = 0

    def reset(self) -> None:
        self.sent.clear()

    def compensate(self, row: dict[str, float]) -> tuple[float, float]:
        v = self.cfg.vehicle
        x, y, yaw, speed = row["x"], row["y"], row["yaw"], max(row["vx"], 0.0)
        # commands in the pipeline: the oldest reaches the wheels first; before the buffer
        # fills, the wheels hold the measured angle
        pending = list(self.sent) + [row["steering_wheel_angle"]] * (self.delay_ticks - len(self.sent))
        for swa in pending[:self.delay_ticks]:
            yaw_rate = speed * math.tan(swa / v.steering_ratio) / v.wheelbase_m
            yaw_mid = yaw + 0.5 * yaw_rate * self.period_s
            x += speed * math.cos(yaw_mid) * self.period_s
            y += speed * math.sin(yaw_mid) * self.period_s
            yaw += yaw_rate * self.period_s
        s, lat, path_heading = self.track.project(x, y, row["s"])
        heading_err = (yaw - path_heading + math.pi) % (2 * math.pi) - math.pi
        plan = self.tracker.plan(s, lat, heading_err, speed)
        future = self.dbw.nominal_swa_rad(plan.yaw_rate_des_rad_s, plan.v_des_m_s, speed, row["wz"])
        u = future - row["steering_wheel_angle_cmd_nominal"]
        if self.delay_ticks:
            self.sent.append(row["steering_wheel_angle_cmd_nominal"] + u)
        return u, math.nan
