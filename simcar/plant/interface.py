"""What the simulation loop needs from a car: the `Plant` protocol and the state it reads.

The loop (`simcar.sim`) runs any plant: the PyBullet car (`PyBulletPlant`), or the
kinematic bicycle (`KinematicBicyclePlant`) that makes loop tests fast. Per 20 Hz
control tick the loop reads the state, computes the commands, calls
`apply_steering` and `apply_drive`, then `step` advances one control period.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol


@dataclass
class VehicleState:
    """One sensor read-out. Pose at the rear-axle centre; rates in the vehicle frame."""

    position_m: tuple[float, float, float]
    quaternion_xyzw: tuple[float, float, float, float]
    rotation: tuple[float, ...]                     # row-major 3x3, world <- vehicle
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    velocity_m_s: tuple[float, float, float]        # vx, vy, vz (vehicle frame, rear axle)
    angular_velocity_rad_s: tuple[float, float, float]   # wx, wy, wz (vehicle frame)
    world_velocity_com_m_s: tuple[float, float, float]
    wheel_speed_rad_s: tuple[float, float, float, float]   # fl, fr, rl, rr
    wheel_angle_rad: tuple[float, float, float, float]     # spin angles fl, fr, rl, rr
    steer_angle_rad: tuple[float, float]                   # road-wheel angles fl, fr


class Plant(Protocol):
    """A car that the loop drives one control period at a time (SI units, radians).

    `eps` is the plant's EPS column (`simcar.plant.eps.EpsColumn`) or None: with one, the
    angle given to `apply_steering` is the column's reference, and the loop reads the
    steering-wheel angle and torque from `eps.angle_rad` and `eps.torque_nm` after `step`.
    """

    eps: Any

    def read_state(self) -> VehicleState:
        """The sensors now: pose at the rear-axle centre, rates in the vehicle frame."""

    def specific_force_m_s2(self, state: VehicleState, prev_world_velocity: tuple[float, float, float],
                            dt_s: float) -> tuple[float, float, float]:
        """What an IMU reports, (dv/dt - g) in the vehicle frame, from two states `dt_s` apart."""

    def apply_steering(self, swa_rad: float, period_s: float) -> None:
        """Steer the road wheels to steering-wheel angle `swa_rad`, reached over the next period."""

    def apply_drive(self, throttle: float, brake: float, speed_m_s: float) -> None:
        """Throttle and brake in [0, 1] for the next period; `speed_m_s` the measured speed."""

    def step(self) -> None:
        """Advance the plant by one control period."""

    def close(self) -> None:
        """Release what the plant holds (a physics client); safe to call twice."""


class RunningGear(Protocol):
    """What carries a car's tyre forces in Python each physics step (simcar.plant.raycast_gear.RaycastGear,
    simcar.plant.rigid_gear.RigidGear): per tyre its normal load and lateral force now (N: fl, fr, rl, rr),
    and `apply_forces()` once per physics step before the world steps, which applies them to the body and
    returns what loads the EPS column (the raycast gear: the front tyres' moments about the steering axes;
    the rigid gear: the front axle's lateral force)."""

    normal_loads_n: list[float]
    lateral_force_n: list[float]

    def apply_forces(self) -> Any:
        ...
