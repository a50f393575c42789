"""A kinematic bicycle on a flat road: a `Plant` with no physics engine, for fast loop tests.

The rear-axle point moves along the heading at speed v; yaw rate is
v tan(delta) / L with delta = swa / steering_ratio, the road-wheel angle moving
linearly to its target over one control period. Speed follows
`dv/dt = throttle * a_drive - brake * a_brake` (a_drive from the drive torque, a_brake
from the brake torque, both over mass and wheel radius). Integrated with explicit
Euler at the physics rate. No slip, no roll or pitch, no wheel dynamics.
"""
from __future__ import annotations

import math

from simcar.constants import GRAVITY_M_S2
from simcar.config import SimConfig
from simcar.plant.interface import VehicleState
from simcar.plant.tracks import Track



class KinematicBicyclePlant:
    """The car as a kinematic bicycle starting at the track's start, rolling at `start_speed_m_s`."""

    def __init__(self, track: Track, cfg: SimConfig, start_speed_m_s: float) -> None:
        self.params = cfg.vehicle
        self._dt_s = 1.0 / cfg.control.physics_hz
        self._steps_per_tick = cfg.physics_steps_per_tick
        x, y, z = (float(c) for c in track.xyz[0])
        self._x, self._y, self._z = x, y, z
        self._yaw = float(track.heading_rad[0])
        self._v = float(start_speed_m_s)
        self._delta = 0.0
        self._delta_rate = 0.0
        self._delta_target = 0.0
        self._accel = 0.0
        self._wheel_angle = 0.0
        self.client = None
        self.eps = None   # no EPS column: an "eps" actuator's reference is taken as the angle

    def read_state(self) -> VehicleState:
        v, yaw, delta = self._v, self._yaw, self._delta
        wz = v * math.tan(delta) / self.params.wheelbase_m
        c, s = math.cos(yaw), math.sin(yaw)
        half = 0.5 * yaw
        q = (0.0, 0.0, math.sin(half), math.cos(half))
        rot = (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
        spin = v / self.params.wheel_radius_m
        return VehicleState(
            position_m=(self._x, self._y, self._z), quaternion_xyzw=q, rotation=rot, roll_rad=0.0, pitch_rad=0.0,
            yaw_rad=yaw, velocity_m_s=(v, 0.0, 0.0), angular_velocity_rad_s=(0.0, 0.0, wz),
            world_velocity_com_m_s=(v * c, v * s, 0.0), wheel_speed_rad_s=(spin,) * 4,
            wheel_angle_rad=(self._wheel_angle,) * 4, steer_angle_rad=(delta, delta))

    def specific_force_m_s2(self, state: VehicleState, prev_world_velocity: tuple[float, float, float],
                            dt_s: float) -> tuple[float, float, float]:
        ax = (state.world_velocity_com_m_s[0] - prev_world_velocity[0]) / dt_s
        ay = (state.world_velocity_com_m_s[1] - prev_world_velocity[1]) / dt_s
        r = state.rotation
        return (r[0] * ax + r[3] * ay, r[1] * ax + r[4] * ay, GRAVITY_M_S2)

    def apply_steering(self, swa_rad: float, period_s: float) -> None:
        self._delta_target = swa_rad / self.params.steering_ratio
        self._delta_rate = (self._delta_target - self._delta) / period_s

    def apply_drive(self, throttle: float, brake: float, speed_m_s: float) -> None:
        p = self.params
        a_drive = p.max_drive_torque_nm / (p.wheel_radius_m * p.mass_kg)
        a_brake = p.max_brake_torque_nm / (p.wheel_radius_m * p.mass_kg)
        self._accel = throttle * a_drive - brake * a_brake

    def step(self) -> None:
        dt, L = self._dt_s, self.params.wheelbase_m
        for _ in range(self._steps_per_tick):
            d = self._delta + self._delta_rate * dt
            self._delta = min(d, self._delta_target) if self._delta_rate >= 0 else max(d, self._delta_target)
            v = self._v
            self._x += v * math.cos(self._yaw) * dt
            self._y += v * math.sin(self._yaw) * dt
            self._yaw += v * math.tan(self._delta) / L * dt
            self._v = max(v + self._accel * dt, 0.0)
            self._wheel_angle += v / self.params.wheel_radius_m * dt

    def close(self) -> None:
        pass

    def __enter__(self) -> "KinematicBicyclePlant":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
