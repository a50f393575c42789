"""The raycast car's running gear: per physics step, a ray down each strut, the struts' forces and
the tyres' forces at the rays' hits, and the EPS column against the tyres' own aligning moment.

The wheels collide with nothing (they only show, spun at the car's speed); the body's collision
box still meets the road past the bump stops. One `rayTestBatch` call casts the four rays along
the body's vertical through the wheel centres (simcar.plant.suspension: compression, strut force,
anti-roll bars). Each tyre's normal load is its strut's force; at the hit, in the road's tangent
plane (the hit normal), it carries

- the drive force (front wheels, throttle x drive torque / 2 / radius) less the brake force
  (viscous below its limit, brake torque / 4 / radius, so a braked car stands still), within the
  friction circle (an ideal traction control and ABS: no longitudinal slip is modelled);
- the lateral force from slip: Fiala's brush force (simcar.plant.tyres) with the relaxation
  length, the cornering stiffness following the load (Pacejka's sin(2 atan) law), below 1-3 m/s
  blended with a damping of the patch's sideways speed (a damped spring at rest);

and the road's normal force along the hit normal. The front tyres' aligning moment, their lateral
force times the mechanical trail plus Fiala's pneumatic trail (shrinking to 0 at full sliding,
changing side in reverse), and their parking scrub (a Coulomb torque fading out by 1 m/s) load the
EPS column. Forces act on the body at the hits, the state read with forward kinematics recomputed
(PyBullet's cached link frames lag one step). All in SI units, one call of `apply_forces` per physics
step (80 Hz by default), before the Vehicle steps the EPS and the world: rays (`_cast_rays`), strut loads
(`_strut_loads`), tyre forces (`_tyre_forces`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import pybullet as p

from simcar.config import SimConfig
from simcar.constants import GRAVITY_M_S2
from simcar.plant.suspension import BUMP_STOP_RATE_FACTOR, RAY_ABOVE_CENTRE_M, strut_for
from simcar.plant.tyres import (LOW_SPEED_BLEND_M_S, LOW_SPEED_DAMPING_RATIO, fiala_force_and_sliding_n,
                                low_speed_weight, parking_scrub_torque_nm, pneumatic_trail_m, relax_deflection_m)

WHEEL_SPIN_MOTOR_NM = 50.0
"""Torque of the motors that spin the (show-only) wheels at the car's speed."""
ROAD_RAY_MASK = 0x3
"""The rays see collision groups 1 and 2 (Bullet's defaults for dynamic and static bodies: the
road); the car's own links are moved to CAR_COLLISION_GROUP, which they do not see."""
CAR_COLLISION_GROUP = 0x4
BRAKE_LOCK_S = 0.02
"""A braked wheel's force is viscous below the brake's limit, stopping its corner's mass in about
this long: at a standstill the brakes hold."""


def load_stiffness_n_rad(scale_n_rad: float, u_per_n: float, normal_load_n: float) -> float:
    """Cornering stiffness (N/rad) at `normal_load_n` from a wheel's two constants: u = Fz u_per_n,
    K = scale u / (1 + u^2) (Pacejka's sin(2 atan u) law without the trigonometry)."""
    u = normal_load_n * u_per_n
    return scale_n_rad * u / (1.0 + u * u)


@dataclass(frozen=True, slots=True)
class WheelConstants:
    """What one corner's ray, strut and tyre need each physics step, worked out once (SI units)."""

    ray_length_m: float
    """From the ray's start above the wheel centre to its end below the tyre at full droop."""
    spring_rate_n_m: float
    damping_per_step_n_m: float
    """The strut's damping over the physics step: force per m of compression change in one step."""
    preload_n: float
    bump_travel_m: float
    bump_stop_rate_n_m: float
    brake_viscosity_ns_m: float
    """A braked wheel's force per m/s of forward speed below the brake's limit (BRAKE_LOCK_S)."""
    low_speed_damping_ns_m: float
    """The damped spring's damping at a standstill (LOW_SPEED_DAMPING_RATIO of critical)."""
    stiffness_scale_n_rad: float
    load_ratio_per_n: float
    """The two constants of load_stiffness_n_rad: K(Fz) = scale u / (1 + u^2), u = Fz load_ratio."""
    droop_compression_m: float
    """The compression with no road within the ray (negative: the wheel hangs at full droop)."""


class RaycastGear:
    """The struts and tyres of `vehicle` (a simcar.plant.vehicle.Vehicle with the "fiala" tyres)."""

    def __init__(self, vehicle, cfg: SimConfig) -> None:
        params, c, body = cfg.vehicle, vehicle.client, vehicle.body
        self.client, self.body, self.params = c, body, params
        for link in range(-1, p.getNumJoints(body, physicsClientId=c)):
            wheel = link in vehicle.wheel_joints
            p.setCollisionFilterGroupMask(body, link, 0 if wheel else CAR_COLLISION_GROUP, 0 if wheel else -1,
                                          physicsClientId=c)
        self.static_loads_n = static = vehicle.static_loads_n
        front = strut_for(static[0], params.ride_frequency_front_hz, params.suspension_damping_ratio,
                          params.bump_travel_m)
        rear = strut_for(static[2], params.ride_frequency_rear_hz, params.suspension_damping_ratio,
                         params.bump_travel_m)
        self.struts = (front, front, rear, rear)
        self.compression_m = [0.0] * 4
        """Each strut's compression from the static height now (m): fl, fr, rl, rr."""
        self.normal_loads_n = list(static)
        """Each tyre's normal load now (N): its strut's force (fl, fr, rl, rr)."""
        self.lateral_force_n = [0.0] * 4
        """Each tyre's lateral force magnitude now (N, + pushing the wheel to its right)."""
        self.friction = [params.tyre_friction] * 4
        """Each tyre's peak friction coefficient on the road under it: fl, fr, rl, rr (the plant sets it
        where the road or the tyres vary, simcar.plant.world)."""
        self._started = False
        self.state_links = list(vehicle.wheel_joints) + [vehicle.steer_joints[0]]
        """The links whose states one getLinkStates call reads each step: the four wheels and a knuckle
        (its z is the body's)."""
        self._wheel_joints = vehicle.wheel_joints
        self._drive_n = [0.0] * 4
        self._brake_n = [0.0] * 4
        self._defl = [0.0] * 4
        self._dt = dt = 1.0 / cfg.control.physics_hz
        r, sigma = params.wheel_radius_m, params.relaxation_length_m
        u0 = 1.0 / params.cornering_stiffness_peak_load_ratio
        self.wheels: tuple[WheelConstants, ...] = tuple(
            # K(Fz) = K0 sin(2 atan(u)) / sin(2 atan(u0)), u = Fz / c2; sin(2 atan u) = 2u / (1 + u^2):
            # load_stiffness_n_rad with these two constants is tyres.load_cornering_stiffness_n_rad
            WheelConstants(RAY_ABOVE_CENTRE_M + r + strut.droop_m, strut.rate_n_m, strut.damping_ns_m / dt,
                           strut.preload_n, strut.bump_travel_m, BUMP_STOP_RATE_FACTOR * strut.rate_n_m,
                           fz0 / GRAVITY_M_S2 / BRAKE_LOCK_S,
                           2.0 * LOW_SPEED_DAMPING_RATIO * math.sqrt(cw / sigma * (fz0 / GRAVITY_M_S2)),
                           cw * (1.0 + u0 * u0) / u0, u0 / fz0, -strut.droop_m)
            for strut, fz0, cw in zip(self.struts, static, vehicle.wheel_cornering_stiffness_n_rad))
        self._bars = ((0, 1, params.anti_roll_front_n_m), (2, 3, params.anti_roll_rear_n_m))
        self._fixed_loads = params.tyre_loads == "static"

    def set_drive(self, throttle: float, brake: float) -> None:
        """Throttle and brake in [0, 1] as rim forces (N) for the physics steps to come; the wheels'
        motors spin them at the car's true forward speed (they only show, and the wheel-speed sensors
        read them)."""
        params = self.params
        r = params.wheel_radius_m
        lin, _ = p.getBaseVelocity(self.body, physicsClientId=self.client)
        _, q = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        qx, qy, qz, qw = q
        speed_m_s = (lin[0] * (1.0 - 2.0 * (qy * qy + qz * qz)) + lin[1] * 2.0 * (qx * qy + qw * qz)
                     + lin[2] * 2.0 * (qx * qz - qw * qy))
        drive_each = throttle * params.max_drive_torque_nm / 2.0 / r if brake <= 0.0 else 0.0
        self._drive_n = [drive_each, drive_each, 0.0, 0.0]
        self._brake_n = [brake * params.max_brake_torque_nm / 4.0 / r] * 4
        p.setJointMotorControlArray(self.body, self._wheel_joints, p.VELOCITY_CONTROL,
                                    targetVelocities=[speed_m_s / r] * 4, forces=[WHEEL_SPIN_MOTOR_NM] * 4,
                                    physicsClientId=self.client)

    def apply_forces(self) -> tuple[float, float]:
        """This physics step's strut and tyre forces, applied to the body at the rays' hits; returns the
        front tyres' moment about the steering axes (N m, their aligning moments and trail, + turning the
        road wheels left) and their parking scrub (N m, a Coulomb torque), which load the EPS column."""
        links = p.getLinkStates(self.body, self.state_links, 1, 1, physicsClientId=self.client)
        hits, comp = self._cast_rays(links)
        loads = self._strut_loads(hits, comp)
        return self._tyre_forces(links, hits, loads)

    def _cast_rays(self, links) -> tuple[list, list[float]]:
        """One ray down each strut (the body's vertical through the wheel centre): the hits, and each
        strut's compression from the static height (a wheel with no road within its ray hangs at full droop)."""
        qx, qy, qz, qw = links[4][5]
        ux, uy, uz = 2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
        a, r = RAY_ABOVE_CENTRE_M, self.params.wheel_radius_m
        starts, ends = [], []
        for i, w in enumerate(self.wheels):
            x, y, z = links[i][0]
            b = a - w.ray_length_m
            starts.append((x + a * ux, y + a * uy, z + a * uz))
            ends.append((x + b * ux, y + b * uy, z + b * uz))
        hits = p.rayTestBatch(starts, ends, collisionFilterMask=ROAD_RAY_MASK, physicsClientId=self.client)
        return hits, [(r + a - hit[2] * w.ray_length_m) if hit[0] >= 0 else w.droop_compression_m
                      for hit, w in zip(hits, self.wheels)]

    def _strut_loads(self, hits, comp: list[float]) -> list[float]:
        """Each strut's force (N, >= 0; 0 off the road): spring, damper over the step, anti-roll bar and
        bump stop; kept as the tyres' normal loads."""
        prev = self.compression_m if self._started else comp
        self._started = True
        self.compression_m = comp
        loads = self.normal_loads_n
        for left, right, bar in self._bars:
            roll = bar * (comp[left] - comp[right])
            for i, extra in ((left, roll), (right, -roll)):
                if hits[i][0] < 0:
                    loads[i] = 0.0
                    continue
                w, ci = self.wheels[i], comp[i]
                f = w.preload_n + w.spring_rate_n_m * ci + w.damping_per_step_n_m * (ci - prev[i]) + extra
                if ci > w.bump_travel_m:
                    f += w.bump_stop_rate_n_m * (ci - w.bump_travel_m)
                loads[i] = f if f > 0.0 else 0.0
        return loads

    def _tyre_forces(self, links, hits, loads: list[float]) -> tuple[float, float]:
        """Each tyre's drive, brake and lateral force in the road's tangent plane at its hit, and the road's
        normal force, applied to the body; returns (column moment, parking scrub) of `apply_forces`."""
        c, body, params, friction = self.client, self.body, self.params, self.friction
        dt, sigma = self._dt, params.relaxation_length_m
        tyre_loads = self.static_loads_n if self._fixed_loads else loads
        defl, force = self._defl, self.lateral_force_n
        hi = LOW_SPEED_BLEND_M_S[1]
        column_load_nm = scrub_nm = 0.0
        t_mech, t_pneu = params.trail_m - params.pneumatic_trail_m, params.pneumatic_trail_m
        sqrt, apply, frame = math.sqrt, p.applyExternalForce, p.WORLD_FRAME
        for i in range(4):
            strut_n = loads[i]
            if strut_n <= 0.0:
                defl[i] = force[i] = 0.0
                continue
            st, hit, w = links[i], hits[i], self.wheels[i]
            nx, ny, nz = hit[4]
            qx, qy, qz, qw = st[5]
            # the wheel's axle (link y) in the road's tangent plane: lateral; forward = lateral x normal
            lx, ly, lz = 2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz + qw * qx)
            d = lx * nx + ly * ny + lz * nz
            lx, ly, lz = lx - d * nx, ly - d * ny, lz - d * nz
            n = sqrt(lx * lx + ly * ly + lz * lz)
            lx, ly, lz = lx / n, ly / n, lz / n
            ex, ey, ez = ly * nz - lz * ny, lz * nx - lx * nz, lx * ny - ly * nx
            vx, vy, vz = st[6]
            v_lat = vx * lx + vy * ly + vz * lz
            v_lon = vx * ex + vy * ey + vz * ez
            fz, mu = tyre_loads[i], friction[i]
            total = mu * fz
            brake = w.brake_viscosity_ns_m * v_lon
            cap = self._brake_n[i]
            brake = cap if brake > cap else -cap if brake < -cap else brake
            fx = self._drive_n[i] - brake
            fx = total if fx > total else -total if fx < -total else fx
            y = defl[i] = relax_deflection_m(defl[i], v_lat, v_lon, sigma, dt)
            rest = total * total - fx * fx
            f, share = 0.0, 1.0
            if rest > 0.0:
                fmax = sqrt(rest)
                stiffness = load_stiffness_n_rad(w.stiffness_scale_n_rad, w.load_ratio_per_n, fz)
                f, share = fiala_force_and_sliding_n(y / sigma, stiffness, fmax)
                speed = abs(v_lon)
                if speed < hi:
                    f += low_speed_weight(speed) * w.low_speed_damping_ns_m * v_lat
                    f = fmax if f > fmax else -fmax if f < -fmax else f
            force[i] = f
            if i < 2:   # the front tyres load the column (a + left lateral force, -f, turns it back)
                column_load_nm -= (t_mech + math.copysign(pneumatic_trail_m(t_pneu, share), v_lon)) * f
                scrub_nm += parking_scrub_torque_nm(mu, fz, v_lon)
            # the road pushes along its normal (the strut's own side force stays in the linkage)
            apply(body, -1, (strut_n * nx + fx * ex - f * lx, strut_n * ny + fx * ey - f * ly,
                             strut_n * nz + fx * ez - f * lz), hit[3], frame, physicsClientId=c)
        return column_load_nm, scrub_nm
