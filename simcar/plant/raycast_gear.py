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
(PyBullet's cached link frames lag one step). All in SI units, one call per physics step (80 Hz by default).
"""
from __future__ import annotations

import math

import pybullet as p

from simcar.config import SimConfig
from simcar.constants import GRAVITY_M_S2
from simcar.plant.suspension import BUMP_STOP_RATE_FACTOR, RAY_ABOVE_CENTRE_M, strut_for
from simcar.plant.tyres import (LOW_SPEED_BLEND_M_S, LOW_SPEED_DAMPING_RATIO, low_speed_weight,
                                parking_scrub_torque_nm, pneumatic_trail_m, relax_deflection_m)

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


class RaycastGear:
    """The struts and tyres of `vehicle` (a simcar.plant.vehicle.Vehicle with the "fiala" tyres)."""

    def __init__(self, vehicle, cfg: SimConfig) -> None:
        self.vehicle = vehicle
        params, c, body = cfg.vehicle, vehicle.client, vehicle.body
        self.client, self.body, self.params = c, body, params
        for link in range(-1, p.getNumJoints(body, physicsClientId=c)):
            wheel = link in vehicle.wheel_joints
            p.setCollisionFilterGroupMask(body, link, 0 if wheel else CAR_COLLISION_GROUP, 0 if wheel else -1,
                                          physicsClientId=c)
        static = vehicle.static_loads_n
        front = strut_for(static[0], params.ride_frequency_front_hz, params.suspension_damping_ratio,
                          params.bump_travel_m)
        rear = strut_for(static[2], params.ride_frequency_rear_hz, params.suspension_damping_ratio,
                         params.bump_travel_m)
        self.struts = (front, front, rear, rear)
        self.compression_m = [0.0] * 4
        """Each strut's compression from the static height now (m): fl, fr, rl, rr."""
        self.lateral_force_n = [0.0] * 4
        """Each tyre's lateral force magnitude now (N, + pushing the wheel to its right)."""
        self.friction = [params.tyre_friction] * 4
        """Each tyre's peak friction coefficient on the road under it: fl, fr, rl, rr (the plant sets it
        where the road or the tyres vary, simcar.plant.world)."""
        self._started = False
        self.state_links = list(vehicle.wheel_joints) + [vehicle.steer_joints[0]]
        """The links whose states one getLinkStates call reads each step: the four wheels and a knuckle
        (its z is the body's)."""
        self._drive_n = [0.0] * 4
        self._brake_n = [0.0] * 4
        self._defl = [0.0] * 4
        self._dt = dt = 1.0 / cfg.control.physics_hz
        r, sigma = params.wheel_radius_m, params.relaxation_length_m
        u0 = 1.0 / params.cornering_stiffness_peak_load_ratio
        self._wheels = []
        for i, (strut, fz0, cw) in enumerate(zip(self.struts, static, vehicle.wheel_cornering_stiffness_n_rad)):
            mass = fz0 / GRAVITY_M_S2
            length = RAY_ABOVE_CENTRE_M + r + strut.droop_m
            # K(Fz) = K0 sin(2 atan(u)) / sin(2 atan(u0)), u = Fz / c2; sin(2 atan u) = 2u / (1 + u^2):
            # load_stiffness_n_rad with these two constants is tyres.load_cornering_stiffness_n_rad
            self._wheels.append((length, strut.rate_n_m, strut.damping_ns_m / dt, strut.preload_n,
                                 strut.bump_travel_m, BUMP_STOP_RATE_FACTOR * strut.rate_n_m, mass / BRAKE_LOCK_S,
                                 2.0 * LOW_SPEED_DAMPING_RATIO * math.sqrt(cw / sigma * mass),
                                 cw * (1.0 + u0 * u0) / u0, u0 / fz0, -strut.droop_m))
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
        p.setJointMotorControlArray(self.body, self.vehicle.wheel_joints, p.VELOCITY_CONTROL,
                                    targetVelocities=[speed_m_s / r] * 4, forces=[WHEEL_SPIN_MOTOR_NM] * 4,
                                    physicsClientId=self.client)

    def step(self) -> None:
        """One physics step: rays, struts, tyre forces at the hits, the EPS column, stepSimulation."""
        c, body, params, vehicle = self.client, self.body, self.params, self.vehicle
        r, dt, sigma, friction = params.wheel_radius_m, self._dt, params.relaxation_length_m, self.friction
        links = p.getLinkStates(body, self.state_links, 1, 1, physicsClientId=c)
        qx, qy, qz, qw = links[4][5]
        ux, uy, uz = 2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
        a = RAY_ABOVE_CENTRE_M
        wheels = self._wheels
        starts, ends = [], []
        for i in range(4):
            x, y, z = links[i][0]
            b = a - wheels[i][0]
            starts.append((x + a * ux, y + a * uy, z + a * uz))
            ends.append((x + b * ux, y + b * uy, z + b * uz))
        hits = p.rayTestBatch(starts, ends, collisionFilterMask=ROAD_RAY_MASK, physicsClientId=c)
        # compression from the static height; no road within the ray: the wheel hangs at full droop
        comp = [(r + a - hit[2] * w[0]) if hit[0] >= 0 else w[10] for hit, w in zip(hits, wheels)]
        prev = self.compression_m if self._started else comp
        self._started = True
        self.compression_m = comp
        loads = vehicle.normal_loads_n
        for left, right, bar in self._bars:
            roll = bar * (comp[left] - comp[right])
            for i, extra in ((left, roll), (right, -roll)):
                if hits[i][0] < 0:
                    loads[i] = 0.0
                    continue
                w, ci = wheels[i], comp[i]
                f = w[3] + w[1] * ci + w[2] * (ci - prev[i]) + extra
                if ci > w[4]:
                    f += w[5] * (ci - w[4])
                loads[i] = f if f > 0.0 else 0.0
        tyre_loads = vehicle.static_loads_n if self._fixed_loads else loads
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
            st, hit, w = links[i], hits[i], wheels[i]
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
            brake = w[6] * v_lon
            cap = self._brake_n[i]
            brake = cap if brake > cap else -cap if brake < -cap else brake
            fx = self._drive_n[i] - brake
            fx = total if fx > total else -total if fx < -total else fx
            y = defl[i] = relax_deflection_m(defl[i], v_lat, v_lon, sigma, dt)
            rest = total * total - fx * fx
            f, share = 0.0, 1.0
            if rest > 0.0:
                fmax = sqrt(rest)
                stiffness = load_stiffness_n_rad(w[8], w[9], fz)
                t = y / sigma
                share = abs(t) * stiffness / (3.0 * fmax)
                f = math.copysign(fmax, t) if share >= 1.0 else stiffness * t * (1.0 - share + share * share / 3.0)
                speed = abs(v_lon)
                if speed < hi:
                    f += low_speed_weight(speed) * w[7] * v_lat
                    f = fmax if f > fmax else -fmax if f < -fmax else f
            force[i] = f
            if i < 2:   # the front tyres load the column (a + left lateral force, -f, turns it back)
                column_load_nm -= (t_mech + math.copysign(pneumatic_trail_m(t_pneu, share), v_lon)) * f
                scrub_nm += parking_scrub_torque_nm(mu, fz, v_lon)
            # the road pushes along its normal (the strut's own side force stays in the linkage)
            apply(body, -1, (strut_n * nx + fx * ex - f * lx, strut_n * ny + fx * ey - f * ly,
                             strut_n * nz + fx * ez - f * lz), hit[3], frame, physicsClientId=c)
        eps = vehicle.eps
        if eps is not None:
            ratio = params.steering_ratio
            vehicle.steer_to_column(eps.step_against(vehicle.eps_reference_rad(), column_load_nm / ratio,
                                                     scrub_nm / ratio))
        p.stepSimulation(physicsClientId=c)
