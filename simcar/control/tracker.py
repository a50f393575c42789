"""Planning layer at 20 Hz: the tracker protocol, and the preview tracker (path curvature
feedforward plus pure pursuit's feedback on lateral and heading error) that turns the reference
path into commanded speed and yaw rate (v_d, w_d), as the paper's upper layer does.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

from simcar.config import SimConfig
from simcar.control.lateral_model import CarModel
from simcar.plant.tracks import Track, limit_speed_for_curvature

OBSERVATION_COLUMNS = ("t", "x", "y", "yaw", "vx", "vy", "wz", "ax", "ay", "s", "lateral_error", "heading_error",
                       "speed", "steering_wheel_angle", "steering_wheel_torque", "steering_wheel_angle_cmd_prev")
"""What a tracker's `command(obs)` may read: the tick's log columns of the pose, body-frame velocities
(rear axle) and yaw rate, specific force, path position and errors, the measured steering-wheel angle
and torque, and the command sent on the previous tick (steering wheel, rad; the measured angle on the
first)."""


@dataclass(frozen=True)
class PlanCommand:
    """The planning layer's output for one tick: the speed and yaw rate it wants (the eq. (5) stage's
    PI/PD switch reads the yaw rate), and either nothing more (drive-by-wire turns the yaw rate into the
    nominal steering command) or the steering-wheel command itself (`swa_cmd_rad`, rad)."""

    v_des_m_s: float
    yaw_rate_des_rad_s: float
    curvature_1_m: float
    swa_cmd_rad: float | None = None


class Tracker(Protocol):
    """The planning layer a `Simulation` drives with: built by `tracker_factory(track, cfg,
    speed_override_m_s, speed_scale)`, called once per tick with the observation (OBSERVATION_COLUMNS).
    `faults`: ticks on which it failed and a fallback commanded (None: it cannot fail that way);
    `fault_summary()`: one line for the user when it failed, else None; `columns`: the observation's
    columns `command` reads (the loop checks them against OBSERVATION_COLUMNS before it drives)."""

    name: str
    columns: tuple[str, ...]
    faults: int | None

    def command(self, obs: Mapping[str, float]) -> PlanCommand: ...

    def fault_summary(self) -> str | None: ...


class PreviewTracker:
    """Planning layer: curvature feedforward from the path plus feedback on the errors.

    `kappa = kappa_path(s + v * curvature_preview_s) - 2 e_y / Ld^2 - 2 e_psi / Ld`, with
    `Ld = max(lookahead_min_m, lookahead_time_s * v)`. The feedback is pure pursuit's
    linearisation (damping 0.71 on a kinematic car); the feedforward removes pure
    pursuit's corner cutting, so on an ideal actuator the car follows curves without
    a standing error. w_d = v_d * kappa. With `[control] understeer_feedforward` the fed-forward
    path curvature is scaled by (1 + K_us v^2 / L), so that the kinematic drive-by-wire steers the
    steady-state angle of a car that understeers (K_us: `CarModel.understeer_gradient_rad_s2_m`).
    """

    name = "preview tracker"
    faults = None
    columns = ("s", "lateral_error", "heading_error", "vx")

    def __init__(self, track: Track, cfg: SimConfig, speed_override_m_s: float | None = None,
                 speed_scale: float = 1.0) -> None:
        self.track = track
        self.params = params = cfg.control
        car = CarModel.from_config(cfg)
        self._understeer_per_v2 = (car.understeer_gradient_rad_s2_m / car.wheelbase_m
                                   if params.understeer_feedforward else 0.0)
        self.speed_override_m_s = speed_override_m_s
        # a scaled profile is re-limited so no curve is planned above max_planned_lateral_accel
        self.speed_profile_m_s = limit_speed_for_curvature(track.curvature_1_m, speed_scale * track.speed_m_s,
                                                           params.max_planned_lateral_accel_m_s2).tolist()
        self._curvature = track.curvature_1_m.tolist()

    def lookahead_m(self, speed_m_s: float) -> float:
        return max(self.params.lookahead_min_m, self.params.lookahead_time_s * speed_m_s)

    def target_speed_m_s(self, s_m: float, speed_m_s: float) -> float:
        if self.speed_override_m_s is not None:
            return self.speed_override_m_s
        s_preview = s_m + self.params.speed_preview_s * max(speed_m_s, 1.0)
        return self.track.interp(self.speed_profile_m_s, s_preview)

    def plan(self, s_m: float, lateral_error_m: float, heading_error_rad: float, speed_m_s: float) -> PlanCommand:
        """Commanded (v_d, w_d) for the rear axle at arc length s with the given path errors."""
        v_des = self.target_speed_m_s(s_m, speed_m_s)
        ld = self.lookahead_m(speed_m_s)
        s_ff = s_m + self.params.curvature_preview_s * max(speed_m_s, 0.0)
        kappa_path = self._curvature[self.track.index_at(s_ff)] if s_ff < self.track.length_m else 0.0
        kappa_path *= 1.0 + self._understeer_per_v2 * speed_m_s * speed_m_s
        curvature = kappa_path - 2.0 * lateral_error_m / (ld * ld) - 2.0 * math.sin(heading_error_rad) / ld
        return PlanCommand(v_des, v_des * curvature, curvature)

    def command(self, obs: Mapping[str, float]) -> PlanCommand:
        return self.plan(obs["s"], obs["lateral_error"], obs["heading_error"], obs["vx"])

    def fault_summary(self) -> str | None:
        return None
