"""The PyBullet MKZ: load the URDF, steer with Ackermann geometry, drive and
brake, and read the sensors a drive-by-wire car reports.

The car is a rigid multibody: a chassis, two steering knuckles and four wheels
whose sphere collision shapes roll on the road (friction 1.0, cone friction
off; see README, "Physics"). Drive and brake torques go through the wheels'
velocity motors, which PyBullet keeps applying between control ticks.

Three running gears, one class each where Python carries tyre forces per physics step:

- the raycast car (`[vehicle] suspension = "raycast"`, the default): struts along rays and the "fiala"
  tyres at the rays' hits (simcar.plant.raycast_gear.RaycastGear);
- the rigid car with the "fiala" tyres: the sphere wheels' contacts carry the normal load and the
  drive/brake force, the lateral force from slip is applied at each contact patch
  (simcar.plant.rigid_gear.RigidGear);
- the rigid car with the "contact" tyres: PyBullet's Coulomb contact carries every force, no Python
  runs per physics step (the contact is a no-slip constraint until it saturates).

Steering: with an EPS (`[actuator] model = "eps"`) the column (simcar.plant.eps)
integrates each physics step against the front tyres' aligning moment and the
steering joints' position motors follow its angle / steering_ratio; otherwise
the joints move to the actuator's output over one control period.
"""
from __future__ import annotations

import math

import numpy as np
import pybullet as p

from simcar.constants import GRAVITY_M_S2
from simcar.config import SimConfig, VehicleParams
from simcar.errors import SimcarError
from simcar.plant.eps import EpsColumn
from simcar.plant.interface import RunningGear, VehicleState
from simcar.plant.steering_actuator import dead_time_substeps
from simcar.plant.raycast_gear import RaycastGear
from simcar.plant.rigid_gear import RigidGear
from simcar.plant.tyres import axle_loads_n
from simcar.resources import urdf_file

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

    def __init__(self, client: int, cfg: SimConfig, start_xyz: np.ndarray, start_yaw_rad: float,
                 start_pitch_rad: float = 0.0, start_roll_rad: float = 0.0, start_speed_m_s: float = 0.0) -> None:
        self.client = client
        self.params = params = cfg.vehicle
        orn = p.getQuaternionFromEuler([start_roll_rad, -start_pitch_rad, start_yaw_rad])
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
        self._check_geometry(joints)
        self._apply_mass(params.mass_kg)
        # place the rear axle (not the centre of mass) at the start point
        self.reset_pose(base, orn, start_speed_m_s)
        self._steer_target_rad = (0.0, 0.0)
        self.tyres = params.tyre_model == "fiala"
        self.raycast = params.suspension == "raycast"
        self.eps = None
        if self.tyres:
            self._init_tyres(cfg)
            if cfg.actuator.model == "eps" and not cfg.actuator.ideal:
                self._init_eps(cfg)
        self.gear: RunningGear | None = (RaycastGear(self, cfg) if self.raycast
                                         else RigidGear(self, cfg) if self.tyres else None)
        """The running gear that carries the tyre forces in Python each physics step: the raycast car's struts
        and tyres (simcar.plant.raycast_gear), the rigid car's "fiala" tyres on its sphere wheels' contacts
        (simcar.plant.rigid_gear); None for the "contact" tyres (PyBullet's contact carries every force)."""
        self.physics_step = self._raycast_step if self.raycast else self._rigid_step

    def _check_geometry(self, joints: dict[str, int]) -> None:
        """SimcarError where `[vehicle]` claims a wheelbase or track the URDF does not have (the geometry is
        the URDF's: tools/make_urdf.py writes it)."""
        c, params = self.client, self.params
        front = p.getJointInfo(self.body, joints["front_left_steer"], physicsClientId=c)[14]
        rear = p.getJointInfo(self.body, joints["rear_left_wheel_spin"], physicsClientId=c)[14]
        urdf = {"wheelbase_m": front[0] - rear[0], "track_m": 2.0 * front[1]}
        for key, value in urdf.items():
            if abs(getattr(params, key) - value) > 1e-6:
                raise SimcarError(f"config [vehicle] {key} = {getattr(params, key)}, but the car's URDF has {value:.4g} m; "
                                  "the geometry is the URDF's: change it in tools/make_urdf.py and rerun it")

    def _apply_mass(self, mass_kg: float) -> None:
        """Make the car's total mass `mass_kg` (`[vehicle] mass_kg`) by scaling the body's mass and inertia
        (the knuckles and wheels keep theirs); nothing changes at the URDF's own mass."""
        c = self.client
        links = range(-1, p.getNumJoints(self.body, physicsClientId=c))
        total = sum(p.getDynamicsInfo(self.body, j, physicsClientId=c)[0] for j in links)
        if abs(mass_kg - total) <= 1e-9 * total:
            return
        base_kg, _, inertia = p.getDynamicsInfo(self.body, -1, physicsClientId=c)[:3]
        scale = (mass_kg - (total - base_kg)) / base_kg
        if scale <= 0.0:
            raise SimcarError(f"config [vehicle] mass_kg = {mass_kg} is lighter than the car's wheels and knuckles "
                              f"({total - base_kg:g} kg); give the whole car's mass")
        p.changeDynamics(self.body, -1, mass=base_kg * scale, localInertiaDiagonal=[i * scale for i in inertia],
                         physicsClientId=c)

    def add_payload(self, mass_kg: float, ahead_of_com_m: float) -> None:
        """A payload of `mass_kg` (people, luggage) as a real body fixed to the car `ahead_of_com_m` ahead of
        its centre of mass (negative: behind), at the centre of mass's height: the car's mass, centre of
        mass and inertias change together, and its springs (set for the car without it) sag under it."""
        c = self.client
        half = (0.4, 0.6, 0.2)   # a box of seats and luggage; its own inertia about its centre
        inertia = [mass_kg / 3.0 * (half[(k + 1) % 3] ** 2 + half[(k + 2) % 3] ** 2) for k in range(3)]
        xyz, q = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        rot = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)
        at = np.asarray(xyz) + rot[:, 0] * ahead_of_com_m
        lin, ang = p.getBaseVelocity(self.body, physicsClientId=c)
        self.payload = p.createMultiBody(baseMass=mass_kg, baseCollisionShapeIndex=-1, basePosition=at.tolist(),
                                         baseOrientation=q, physicsClientId=c)
        p.changeDynamics(self.payload, -1, localInertiaDiagonal=inertia, linearDamping=0.0, angularDamping=0.0,
                         physicsClientId=c)
        p.resetBaseVelocity(self.payload, lin, ang, physicsClientId=c)
        joint = p.createConstraint(self.body, -1, self.payload, -1, p.JOINT_FIXED, [0, 0, 0],
                                   [ahead_of_com_m, 0.0, 0.0], [0, 0, 0], physicsClientId=c)
        p.changeConstraint(joint, maxForce=1e7, physicsClientId=c)

    def _init_tyres(self, cfg: SimConfig) -> None:
        params, c = self.params, self.client
        for j in self.wheel_joints:
            p.changeDynamics(self.body, j, anisotropicFriction=[1.0, 0.0, 1.0], physicsClientId=c)
        mass = sum(p.getDynamicsInfo(self.body, j, physicsClientId=c)[0] for j in range(-1, p.getNumJoints(
            self.body, physicsClientId=c)))
        # centre of mass of the whole car, ahead of the rear axle (the URDF's, not a guess)
        com_x = (p.getDynamicsInfo(self.body, -1, physicsClientId=c)[0] * self.com_offset_m[0]
                 + sum(p.getDynamicsInfo(self.body, j, physicsClientId=c)[0] * params.wheelbase_m
                       for j in (*self.steer_joints, self.wheel_joints[0], self.wheel_joints[1]))) / mass
        self.mass_kg, self.com_from_rear_axle_m = mass, com_x
        self.yaw_inertia_kg_m2 = self._yaw_inertia(mass)
        front, rear = axle_loads_n(mass, params.wheelbase_m, com_x, GRAVITY_M_S2)
        self.static_loads_n = (front / 2, front / 2, rear / 2, rear / 2)
        self.wheel_cornering_stiffness_n_rad = ((params.cornering_stiffness_front_n_rad / 2,) * 2
                                                + (params.cornering_stiffness_rear_n_rad / 2,) * 2)
        """Each tyre's cornering stiffness at its static load (N/rad): fl, fr, rl, rr."""
        self._dt_s = 1.0 / cfg.control.physics_hz

    def _yaw_inertia(self, mass_kg: float) -> float:
        """The whole car's moment of inertia about the vertical through its centre of mass (kg m^2)."""
        c = self.client
        parts = [(p.getDynamicsInfo(self.body, -1, physicsClientId=c), p.getBasePositionAndOrientation(
            self.body, physicsClientId=c)[0])]
        parts += [(p.getDynamicsInfo(self.body, j, physicsClientId=c), p.getLinkState(self.body, j, physicsClientId=c)[0])
                  for j in range(p.getNumJoints(self.body, physicsClientId=c))]
        cx = sum(d[0] * xyz[0] for d, xyz in parts) / mass_kg
        cy = sum(d[0] * xyz[1] for d, xyz in parts) / mass_kg
        return sum(d[2][2] + d[0] * ((xyz[0] - cx) ** 2 + (xyz[1] - cy) ** 2) for d, xyz in parts)

    def _init_eps(self, cfg: SimConfig) -> None:
        self.eps = EpsColumn(cfg.actuator, self.params, self._dt_s)
        n = cfg.physics_steps_per_tick
        per_sub = n // cfg.actuator.substeps
        d = dead_time_substeps(cfg.actuator, cfg.control.control_period_s)
        # the delayed reference switches to this tick's value r = D mod substeps substeps into the period
        self._switch_step = (d % cfg.actuator.substeps) * per_sub
        self._ref_prev = self._ref_new = 0.0
        self._steer_sent = math.nan
        self._tick_step = 0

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
        """Move the front wheels to the road-wheel angle for `swa_rad` over one control period.

        With an EPS, `swa_rad` is instead the EPS's delayed reference for this period: the value
        the dead-time FIFO holds at the period's end. It takes over from the previous reference
        (D mod substeps) substeps into the period, D the dead time in substeps, which is where
        the FIFO switches; the column then follows it physics step by physics step.
        """
        if self.eps is not None:
            self._ref_prev, self._ref_new = self._ref_new, float(swa_rad)
            self._tick_step = 0
            return
        delta = max(-MAX_ROAD_WHEEL_ANGLE_RAD, min(MAX_ROAD_WHEEL_ANGLE_RAD, swa_rad / self.params.steering_ratio))
        self._steer_joints_to(ackermann_angles(delta, self.params.wheelbase_m, self.params.track_m), period_s)

    def apply_drive(self, throttle: float, brake: float, speed_m_s: float) -> None:
        """Throttle and brake in [0, 1]: front-wheel drive torque, brake torque on all four wheels.

        Traction control: the driven wheels' motors aim at no more than TRACTION_SLIP above the
        car's speed, so full throttle cannot spin them up (which would cost the tyres their grip).
        """
        r = self.params.wheel_radius_m
        if self.raycast:
            self.gear.set_drive(throttle, brake)
            return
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

    @property
    def normal_loads_n(self) -> list[float]:
        """Each tyre's normal load now (N): fl, fr, rl, rr (the raycast car's struts, the rigid car's contacts;
        NaN under the "contact" tyres, whose loads PyBullet keeps)."""
        return self.gear.normal_loads_n if self.gear is not None else [math.nan] * 4

    def _rigid_step(self) -> None:
        """`physics_step` of the rigid car: its tyres' lateral forces (simcar.plant.rigid_gear), the EPS
        column against the front axle's, then one physics step."""
        front_n = self.gear.apply_forces()
        if self.eps is not None:
            ref = self.eps_reference_rad()
            self.steer_to_column(self.eps.step(ref, front_n))
        p.stepSimulation(physicsClientId=self.client)

    def _raycast_step(self) -> None:
        """`physics_step` of the raycast car: its struts' and tyres' forces (simcar.plant.raycast_gear), the
        EPS column against the front tyres' moments, then one physics step."""
        column_nm, scrub_nm = self.gear.apply_forces()
        if self.eps is not None:
            ratio = self.params.steering_ratio
            self.steer_to_column(self.eps.step_against(self.eps_reference_rad(), column_nm / ratio, scrub_nm / ratio))
        p.stepSimulation(physicsClientId=self.client)

    def eps_reference_rad(self) -> float:
        """The EPS's delayed reference (rad) for this physics step; counts the step within the period."""
        ref = self._ref_new if self._tick_step >= self._switch_step else self._ref_prev
        self._tick_step += 1
        return ref

    def steer_to_column(self, swa_rad: float) -> None:
        """The joints' targets for the EPS column's angle at the end of this physics step: each joint
        travels there at the constant rate that reaches it at the step's end (position gain 1), through
        Bullet's substeps. Skipped while the column stands still (Coulomb friction holds it), when the
        motors already hold that target."""
        if swa_rad == self._steer_sent:
            return
        self._steer_sent = swa_rad
        ratio = self.params.steering_ratio
        delta = max(-MAX_ROAD_WHEEL_ANGLE_RAD, min(MAX_ROAD_WHEEL_ANGLE_RAD, swa_rad / ratio))
        self._steer_joints_to(ackermann_angles(delta, self.params.wheelbase_m, self.params.track_m), self._dt_s)

    def _steer_joints_to(self, targets: tuple[float, float], duration_s: float) -> None:
        """Each steering joint (left, right) to its target at the constant rate that reaches it in
        `duration_s` (position gain 1: the motor closes what is left within one solver step, at most
        rate x step), so when the wheels turn does not depend on the physics step."""
        for j, target, start in zip(self.steer_joints, targets, self._steer_target_rad):
            p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, targetPosition=target,
                                    force=self.params.steer_joint_force_nm,
                                    maxVelocity=max(abs(target - start) / duration_s * (1.0 + 1e-9), 1e-9),
                                    positionGain=1.0, velocityGain=1.0, physicsClientId=self.client)
        self._steer_target_rad = targets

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
