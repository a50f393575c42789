"""The PyBullet MKZ: load the URDF, steer with Ackermann geometry, drive and
brake, and read the sensors a drive-by-wire car reports.

The car is a rigid multibody: a chassis, two steering knuckles and four wheels
whose sphere collision shapes roll on the road (friction 1.0, cone friction
off; see README, "Physics"). Steering joints follow the actuator's output
through position motors; drive and brake torques go through the wheels'
velocity motors, which PyBullet keeps applying between control ticks, so no
Python runs per physics step.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as p

from simcar.config import VehicleParams
from simcar.plant.interface import VehicleState
from simcar.resources import urdf_file

GRAVITY_M_S2 = 9.81
MAX_ROAD_WHEEL_ANGLE_RAD = 0.7
TRACTION_SLIP = 0.08
"""Traction control: longitudinal slip the drive may reach before it stops adding torque."""
TRACTION_MARGIN_M_S = 0.5
"""Traction control: extra wheel speed allowed at a standstill (m/s at the rim)."""


def ackermann_angles(delta_rad: float, wheelbase_m: float, track_m: float) -> tuple[float, float]:
    """(left, right) road-wheel angles whose axes meet on the rear-axle line for bicycle angle delta."""
    if abs(delta_rad) < 1e-9:
        return 0.0, 0.0
    t = math.tan(delta_rad)
    left = math.atan(wheelbase_m * t / (wheelbase_m - 0.5 * track_m * t))
    right = math.atan(wheelbase_m * t / (wheelbase_m + 0.5 * track_m * t))
    return left, right


def steering_wheel_torque_nm(params: VehicleParams, delta_rad: float, vx_m_s: float, vy_m_s: float,
                             wz_rad_s: float, swa_rate_rad_s: float) -> float:
    """Torque on the steering column: the front tyres' aligning moment that the power
    assist does not carry, plus column damping (Nm at the steering wheel)."""
    if vx_m_s > 0.5:
        slip_front_rad = delta_rad - math.atan2(vy_m_s + params.wheelbase_m * wz_rad_s, vx_m_s)
    else:
        slip_front_rad = 0.0
    aligning_nm = params.cornering_stiffness_front_n_rad * slip_front_rad * params.trail_m
    return ((1.0 - params.power_assist_ratio) * aligning_nm / params.steering_ratio
            + params.column_damping_nms_rad * swa_rate_rad_s)


class Vehicle:
    """The car in one PyBullet client."""

    def __init__(self, client: int, params: VehicleParams, start_xyz: np.ndarray, start_yaw_rad: float,
                 start_pitch_rad: float = 0.0, start_speed_m_s: float = 0.0) -> None:
        self.client = client
        self.params = params
        orn = p.getQuaternionFromEuler([0.0, -start_pitch_rad, start_yaw_rad])
        base = np.asarray(start_xyz, float) + [0.0, 0.0, params.wheel_radius_m + 0.003]
        self.body = p.loadURDF(str(urdf_file()), base.tolist(), orn, physicsClientId=client,
                               flags=p.URDF_USE_INERTIA_FROM_FILE)
        joints = {p.getJointInfo(self.body, j, physicsClientId=client)[1].decode(): j
                  for j in range(p.getNumJoints(self.body, physicsClientId=client))}
        self.steer_joints = (joints["front_left_steer"], joints["front_right_steer"])
        self.wheel_joints = (joints["front_left_wheel_spin"], joints["front_right_wheel_spin"],
                             joints["rear_left_wheel_spin"], joints["rear_right_wheel_spin"])
        self._all_joints = list(self.steer_joints) + list(self.wheel_joints)
        # the base's reported frame is its inertial frame: keep the offset to the rear axle
        self.com_offset_m = np.array(p.getDynamicsInfo(self.body, -1, physicsClientId=client)[3])
        for j in joints.values():
            p.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, force=0, physicsClientId=client)
            p.changeDynamics(self.body, j, lateralFriction=params.tyre_friction, rollingFriction=0.0,
                             spinningFriction=0.0, linearDamping=0.0, angularDamping=0.0,
                             physicsClientId=client)
        p.changeDynamics(self.body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
        # place the rear axle (not the centre of mass) at the start point
        self.reset_pose(base, orn, start_speed_m_s)
        self._last_delta = 0.0

    def reset_pose(self, axle_xyz: np.ndarray, quaternion_xyzw, speed_m_s: float) -> None:
        rot = np.array(p.getMatrixFromQuaternion(quaternion_xyzw)).reshape(3, 3)
        com = np.asarray(axle_xyz, float) + rot @ self.com_offset_m
        p.resetBasePositionAndOrientation(self.body, com.tolist(), quaternion_xyzw, physicsClientId=self.client)
        forward = rot[:, 0] * speed_m_s
        p.resetBaseVelocity(self.body, forward.tolist(), [0, 0, 0], physicsClientId=self.client)
        for j in self.wheel_joints:
            p.resetJointState(self.body, j, 0.0, speed_m_s / self.params.wheel_radius_m, physicsClientId=self.client)
        for j in self.steer_joints:
            p.resetJointState(self.body, j, 0.0, 0.0, physicsClientId=self.client)

    def apply_steering(self, swa_rad: float, period_s: float) -> None:
        """Move the front wheels to the road-wheel angle for `swa_rad` over one control period."""
        delta = max(-MAX_ROAD_WHEEL_ANGLE_RAD, min(MAX_ROAD_WHEEL_ANGLE_RAD, swa_rad / self.params.steering_ratio))
        left, right = ackermann_angles(delta, self.params.wheelbase_m, self.params.track_m)
        # the joints travel at the rate that reaches the target at the period's end
        rate = max(abs(delta - self._last_delta) / period_s * 1.05, 0.05)
        for j, target in zip(self.steer_joints, (left, right)):
            p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, targetPosition=target,
                                    force=self.params.steer_joint_force_nm, maxVelocity=rate,
                                    physicsClientId=self.client)
        self._last_delta = delta

    def apply_drive(self, throttle: float, brake: float, speed_m_s: float) -> None:
        """Throttle and brake in [0, 1]: front-wheel drive torque, brake torque on all four wheels.

        Traction control: the driven wheels' motors aim at no more than TRACTION_SLIP above the
        car's speed, so full throttle cannot spin them up (which would cost the tyres their grip).
        """
        r = self.params.wheel_radius_m
        fl, fr, rl, rr = self.wheel_joints
        brake_each = brake * self.params.max_brake_torque_nm / 4.0
        drive_each = throttle * self.params.max_drive_torque_nm / 2.0
        for j in (fl, fr):
            if brake > 0.0:
                p.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                        force=brake_each, physicsClientId=self.client)
            else:
                target = (max(speed_m_s, 0.0) * (1.0 + TRACTION_SLIP) + TRACTION_MARGIN_M_S) / r
                p.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, targetVelocity=target,
                                        force=drive_each, physicsClientId=self.client)
        for j in (rl, rr):
            p.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                    force=brake_each, physicsClientId=self.client)

    def read_state(self) -> VehicleState:
        c = self.client
        com, q = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        lin, ang = p.getBaseVelocity(self.body, physicsClientId=c)
        rot = p.getMatrixFromQuaternion(q)
        # rows of the rotation matrix (world <- body): columns are body axes in world
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
        ox, oy, oz = self.com_offset_m
        axle = (com[0] - (r00 * ox + r01 * oy + r02 * oz),
                com[1] - (r10 * ox + r11 * oy + r12 * oz),
                com[2] - (r20 * ox + r21 * oy + r22 * oz))
        # velocity of the rear-axle point: v_com + w x (axle - com)
        dx, dy, dz = axle[0] - com[0], axle[1] - com[1], axle[2] - com[2]
        vax = lin[0] + ang[1] * dz - ang[2] * dy
        vay = lin[1] + ang[2] * dx - ang[0] * dz
        vaz = lin[2] + ang[0] * dy - ang[1] * dx
        vx = r00 * vax + r10 * vay + r20 * vaz
        vy = r01 * vax + r11 * vay + r21 * vaz
        vz = r02 * vax + r12 * vay + r22 * vaz
        wx = r00 * ang[0] + r10 * ang[1] + r20 * ang[2]
        wy = r01 * ang[0] + r11 * ang[1] + r21 * ang[2]
        wz = r02 * ang[0] + r12 * ang[1] + r22 * ang[2]
        roll, pitch, yaw = p.getEulerFromQuaternion(q)
        states = p.getJointStates(self.body, self._all_joints, physicsClientId=c)
        return VehicleState(
            position_m=axle, quaternion_xyzw=q, rotation=rot, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw,
            velocity_m_s=(vx, vy, vz), angular_velocity_rad_s=(wx, wy, wz), world_velocity_com_m_s=lin,
            wheel_speed_rad_s=tuple(s[1] for s in states[2:]), wheel_angle_rad=tuple(s[0] for s in states[2:]),
            steer_angle_rad=(states[0][0], states[1][0]))

    def specific_force_m_s2(self, state: VehicleState, prev_world_velocity: tuple[float, float, float],
                            dt_s: float) -> tuple[float, float, float]:
        """What an IMU at the centre of mass reports: (dv/dt - g) in the vehicle frame."""
        ax = (state.world_velocity_com_m_s[0] - prev_world_velocity[0]) / dt_s
        ay = (state.world_velocity_com_m_s[1] - prev_world_velocity[1]) / dt_s
        az = (state.world_velocity_com_m_s[2] - prev_world_velocity[2]) / dt_s + GRAVITY_M_S2
        r = state.rotation
        return (r[0] * ax + r[3] * ay + r[6] * az, r[1] * ax + r[4] * ay + r[7] * az,
                r[2] * ax + r[5] * ay + r[8] * az)
