"""The two things that can sit in the simulation's compensator hook.

- `LearnedCompensator`: the paper's method. A trained ensemble predicts the
  future steering error e(t + tau) from its own ring buffer of taps; the eq. (5)
  PI/PD stage turns the prediction into a feedforward term added to the
  nominal command. Any model fault, and any stretch where the predictions stop
  matching what happens, gives zero compensation and is counted.
- `ModelBasedCompensator`: the model-based reference. It predicts the car's
  state over the dead time with a dynamic bicycle (linear tyres, measured
  lateral velocity and yaw rate) driven by the commands already in the
  actuator's pipeline through the actuator model it is told, and sends now what
  the tracker would command at that future state.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Any, Protocol

from simcar.config import SimConfig
from simcar.control.authority import Authority
from simcar.control.feedforward import FeedforwardCompensator
from simcar.control.lateral_model import (E_PSI, E_Y, MEASURED_STATE_COLUMNS, ActuatorModel, CarModel, LateralModel,
                                          Pipeline)
from simcar.control.drive_by_wire import DbwSteering
from simcar.control.tracker import PreviewTracker
from simcar.plant.tracks import Track


class CommandCompensator(Protocol):
    """What sits between the nominal command and the actuator; everything the loop reads of it.

    `faults`: ticks on which it gave zero compensation for a fault; `authority`: the scale (0-1) it
    applied this tick (NaN: it has none); `last_spread_rad`: its predictor's ensemble spread this tick
    (NaN: none); `predictor`: the predictor fault injection wraps (None: none); `columns`: the log row's
    columns `compensate` reads (the loop checks them against simcar.logs' columns before it drives)."""

    name: str
    columns: tuple[str, ...]
    faults: int
    authority: float
    last_spread_rad: float
    predictor: Any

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

    Adaptation (`correction`, a simcar.control.adaptation.PredictionCorrection, or None): the monitor's
    pairs (ê(t - h), outcome) also fit a linear correction of the prediction online, applied before the
    filter while its own guards trust it.
    """

    name = "learned"

    def __init__(self, predictor, cfg: SimConfig, correction=None) -> None:
        self.predictor = predictor
        self.correction = correction
        self.columns = tuple(dict.fromkeys((*predictor.features, "steering_wheel_angle_cmd_nominal",
                                            "steering_wheel_angle", "yaw_rate_des")))
        self.stage = FeedforwardCompensator(cfg.compensator, cfg.control.control_period_s)
        self.horizon_ticks = int(predictor.horizon_ticks)
        self._max_residual_rad = float(cfg.compensator.max_prediction_residual_rad)
        self._max_prediction_rad = float(cfg.compensator.max_abs_prediction_rad)
        self._residual_keep = math.exp(-cfg.control.control_period_s / cfg.compensator.residual_time_constant_s)
        c = cfg.compensator
        self._authority = Authority(c.spread_full_authority_rad, c.spread_zero_authority_rad, c.range_margin_std,
                                    c.authority_time_constant_s, cfg.control.control_period_s)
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
        self._authority.reset()
        self._e_filtered = math.nan
        if self.correction is not None:
            self.correction.reset()

    @property
    def authority(self) -> float:
        """The authority factor applied this tick (simcar.control.authority.Authority's)."""
        return self._authority.factor

    @property
    def last_spread_rad(self) -> float:
        """The predictor's ensemble spread this tick (rad), as the authority last read it."""
        return self._authority.last_spread_rad

    def _monitor(self, row: dict[str, float]) -> bool:
        """Fold in the residual of the prediction made `horizon` ticks ago; True while tripped."""
        if len(self._sent) == self.horizon_ticks:
            e_old, u_old = self._sent[0]
            outcome = row["steering_wheel_angle_cmd_nominal"] - row["steering_wheel_angle"] + u_old
            residual = e_old - outcome
            if self.correction is not None:
                self.correction.update(e_old, outcome)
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
            e_used = e_hat if self.correction is None else self.correction.apply(e_hat)
            u = self.stage.step(self._filtered(e_used), row["yaw_rate_des"])
        u *= self._authority.update(self.predictor)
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


class ModelBasedCompensator:
    """Send now the nominal command for the state the car will be in once this command acts.

    Each tick the measured state (path errors, lateral velocity, yaw rate, measured steering angle)
    is rolled forward through the commands still in the actuator's pipeline with the controllers'
    dynamic bicycle (`simcar.control.lateral_model`: linear tyres) behind the actuator model it is
    told, and the tracker's command at that predicted state is sent now. Told the true dead time
    only (`ActuatorModel(d)`: no lag, gain 1) or the identified model (dead time, lag, gain); with a
    learned `residual` of the told model (an OnlinePredictor, simcar.learn.actuator_residual), the
    rollout's end is corrected by `residual_gain` times it (lateral_model.Pipeline), and by the
    factor of its online guards `residual_guards` (simcar.control.mpc.residual_guards).
    """

    def __init__(self, track: Track, cfg: SimConfig, actuator: ActuatorModel, name: str = "model_based",
                 speed_override_m_s: float | None = None, speed_scale: float = 1.0, residual=None,
                 residual_gain: float = 1.0, residual_guards=(None, None)) -> None:
        self.name = name
        self.cfg = cfg
        self.actuator = ActuatorModel.ideal() if cfg.actuator.ideal else actuator
        self.delay_ticks = self.actuator.dead_time_ticks
        self.period_s = cfg.control.control_period_s
        self.track = track
        self.car = CarModel.from_config(cfg)
        self.model = LateralModel(self.car, self.actuator, self.period_s)
        self.pipeline = Pipeline(self.model, None if cfg.actuator.ideal else residual, residual_gain,
                                 *((None, None) if cfg.actuator.ideal else residual_guards))
        self.columns = tuple(dict.fromkeys((*MEASURED_STATE_COLUMNS, "vx", "s", "steering_wheel_angle_cmd_nominal",
                                            *(self.pipeline.residual.features if self.pipeline.residual else ()))))
        self.tracker = PreviewTracker(track, cfg, speed_override_m_s, speed_scale)
        self.dbw = DbwSteering(cfg.vehicle, cfg.control)
        self._curvature = track.curvature_1_m.tolist()
        self.faults = 0
        self.authority = math.nan
        self.last_spread_rad = math.nan
        self.predictor = None

    def reset(self) -> None:
        self.pipeline.reset()

    def compensate(self, row: dict[str, float]) -> tuple[float, float]:
        d, period = self.delay_ticks, self.period_s
        speed = max(row["vx"], 0.0)
        s = row["s"]
        kappas = [self._curvature[self.track.index_at(s + speed * period * (j + 0.5))] for j in range(d)]
        self.model.discretise(speed)
        z = self.pipeline.state_after(row, kappas)
        s_future = s + speed * period * d
        plan = self.tracker.plan(s_future, float(z[E_Y]), float(z[E_PSI]), speed)
        future = self.dbw.nominal_swa_rad(plan.yaw_rate_des_rad_s, plan.v_des_m_s, speed, row["wz"])
        u = future - row["steering_wheel_angle_cmd_nominal"]
        self.pipeline.push(row["steering_wheel_angle_cmd_nominal"] + u)
        return u, math.nan
