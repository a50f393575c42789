"""The rigid car's running gear: its "fiala" tyres on the sphere wheels' PyBullet contacts.

The wheels' contacts carry the normal load and the drive and brake forces (their friction along the axle is
removed, anisotropic friction); each physics step `apply_forces` computes each wheel's lateral force from its
slip (simcar.plant.tyres: Fiala's brush force, the friction circle with the contact's longitudinal force,
the relaxation length integrated exactly) and applies it at the contact patch. Normal and longitudinal forces
are read from the contacts every NORMAL_LOAD_EVERY physics steps through a low-pass (load transfer and wheel
lift act). SI units.
"""
from __future__ import annotations

import math

import pybullet as p

from simcar.config import SimConfig
from simcar.plant.tyres import fiala_force_and_sliding_n, relax_deflection_m

NORMAL_LOAD_EVERY = 4
"""The "fiala" tyres read normal and longitudinal contact forces every this many physics steps."""
TYRE_LOAD_FILTER_S = 0.03
"""Time constant (s) of the low-pass on those forces: the tyre's load as the carcass and suspension
carry it. On a triangle-mesh road PyBullet's sphere contact is impulsive (a wheel reports no contact
in 27-43 % of the steps while carrying the right mean load); unfiltered, the tyre loses its lateral
force in those steps and the car skates sideways (0.29 m over 100 m of a straight 5 % grade)."""



class RigidGear:
    """The "fiala" tyres of the rigid car `vehicle` (a simcar.plant.vehicle.Vehicle)."""

    def __init__(self, vehicle, cfg: SimConfig) -> None:
        self.client, self.body, self.params = vehicle.client, vehicle.body, cfg.vehicle
        self.wheel_joints = vehicle.wheel_joints
        self.wheel_cornering_stiffness_n_rad = vehicle.wheel_cornering_stiffness_n_rad
        self.normal_loads_n = list(vehicle.static_loads_n)
        """Each tyre's normal load, read from its contact through the low-pass (N): fl, fr, rl, rr."""
        self.lateral_force_n = [0.0] * 4
        """Each tyre's lateral force magnitude now (N, + pushing the wheel to its right)."""
        self._fx = [0.0] * 4
        self._defl = [0.0] * 4
        self._link_index = {j: i for i, j in enumerate(self.wheel_joints)}
        self._dt_s = 1.0 / cfg.control.physics_hz
        self._load_keep = math.exp(-NORMAL_LOAD_EVERY * self._dt_s / TYRE_LOAD_FILTER_S)
        self._step_count = 0

    def apply_forces(self) -> float:
        """This physics step's tyre lateral forces, applied at the contact patches; returns the front axle's
        lateral force (N, + to the left of the wheels), which loads the EPS column."""
        c, body, r = self.client, self.body, self.params.wheel_radius_m
        if self._step_count % NORMAL_LOAD_EVERY == 0:
            self._read_contacts()
        self._step_count += 1
        links = p.getLinkStates(body, self.wheel_joints, computeLinkVelocity=1, physicsClientId=c)
        mu, sigma, dt = self.params.tyre_friction, self.params.relaxation_length_m, self._dt_s
        fz, fx, defl, force = self.normal_loads_n, self._fx, self._defl, self.lateral_force_n
        cw = self.wheel_cornering_stiffness_n_rad
        apply = p.applyExternalForce
        sqrt = math.sqrt
        for i in range(4):
            st = links[i]
            qx, qy, qz, qw = st[5]
            # the wheel's axle (link y) in the world; on the road plane: lateral (lx, ly), forward (ly, -lx)
            lx, ly = 2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz)
            n = sqrt(lx * lx + ly * ly)
            lx, ly = lx / n, ly / n
            v = st[6]
            v_lat = v[0] * lx + v[1] * ly
            v_lon = v[0] * ly - v[1] * lx
            y = defl[i] = relax_deflection_m(defl[i], v_lat, v_lon, sigma, dt)
            # Fiala brush force within the friction circle; tan(alpha) = y / sigma
            total = mu * fz[i] if fz[i] > 0.0 else 0.0
            rest = total * total - fx[i] * fx[i]
            f = fiala_force_and_sliding_n(y / sigma, cw[i], sqrt(rest))[0] if rest > 0.0 else 0.0
            force[i] = f
            pos = st[4]
            apply(body, self.wheel_joints[i], (-f * lx, -f * ly, 0.0), (pos[0], pos[1], pos[2] - r),
                  p.WORLD_FRAME, physicsClientId=c)
        return -(force[0] + force[1])

    def _read_contacts(self) -> None:
        """Normal load and longitudinal force of each wheel's contact, from the last solve."""
        fz, fx = [0.0] * 4, [0.0] * 4
        index = self._link_index
        links = None
        for cp in p.getContactPoints(bodyA=self.body, physicsClientId=self.client):
            i = index.get(cp[3])
            if i is None:
                continue
            if links is None:
                links = p.getLinkStates(self.body, self.wheel_joints, physicsClientId=self.client)
            qx, qy, qz, qw = links[i][5]
            lx, ly = 2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz)
            n = math.sqrt(lx * lx + ly * ly)
            f1, d1, f2, d2 = cp[10], cp[11], cp[12], cp[13]
            fz[i] += cp[9]
            fx[i] += ((f1 * d1[0] + f2 * d2[0]) * ly - (f1 * d1[1] + f2 * d2[1]) * lx) / n
        keep = self._load_keep
        self.normal_loads_n = [keep * a + (1.0 - keep) * b for a, b in zip(self.normal_loads_n, fz)]
        self._fx = [keep * a + (1.0 - keep) * b for a, b in zip(self._fx, fx)]
