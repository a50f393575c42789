"""The two things that can sit in the simulation's compensator hook.

- `LearnedCompensator`: the paper's method. A trained ensemble predicts the
  future steering error e(t + tau) from its own ring buffer of taps; the eq. (5)
  PI/PD stage turns the prediction into a feedforward term added to the
  nominal command. Any model fault gives zero compensation and is counted.
- `KnownDelayCompensator`: the model-based reference that is told the true dead
  time. Like Autoware's MPC it predicts the car's state over the dead time with
  a kinematic bicycle driven by the commands already in the actuator's
  pipeline, and sends now what the tracker would command at that future state.
"""
from __future__ import annotations

import math
from collections import deque

from simcar.compensator import FeedforwardCompensator
from simcar.config import SimConfig
from simcar.control import DbwSteering, PreviewTracker
from simcar.tracks import Track


class LearnedCompensator:
    """Predictor (e.g. `simcar.nn.infer.OnlinePredictor`) + eq. (5) stage."""

    name = "learned"

    def __init__(self, predictor, cfg: SimConfig) -> None:
        self.predictor = predictor
        self.stage = FeedforwardCompensator(cfg.compensator, cfg.control.control_period_s)
        self.model_faults = 0
        self.warmup_ticks = 0
        self._predicting = False

    def reset(self) -> None:
        self.predictor.reset()
        self.stage.reset()
        self.model_faults = 0
        self.warmup_ticks = 0
        self._predicting = False

    def compensate(self, row: dict[str, float]) -> tuple[float, float]:
        try:
            e_hat = float(self.predictor.step(row))
        except Exception:   # a broken model must never take the car down with it
            self.model_faults += 1
            self.stage.reset()
            return 0.0, math.nan
        if math.isnan(e_hat) and not self._predicting:
            self.warmup_ticks += 1   # taps still filling: no prediction yet, not a fault
            return 0.0, e_hat
        self._predicting = True
        return self.stage.step(e_hat, row["yaw_rate_des"]), e_hat

    @property
    def faults(self) -> int:
        return self.stage.faults + self.model_faults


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
