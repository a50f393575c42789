"""The electric power steering column after the dead time: a position loop against the road.

Pure Python, no PyBullet. Everything is at the steering wheel (rad, N m): the
column angle theta is the steering-wheel angle, the road-wheel angle is
theta / steering_ratio.

    demand  T_d = clip(kp e + ki integral(e) - kd omega, +-eps_max_torque_nm),  e = reference - theta
    column  J domega/dt = T_d / (1 - assist) - T_load - b omega - T_c sign(omega),  |omega| <= rate_limit
    load    T_load = trail * F_y,front / steering_ratio  (the raycast car: its own aligning moment, `step_against`)

T_d is what the drive-by-wire sends the EPS in place of a driver's torque (the
`steering_wheel_torque` of the log); the assist motor multiplies it by
1 / (1 - power_assist_ratio). F_y,front is the front axle's lateral force
(positive to the left), so the aligning moment turns the wheels back towards
the straight. The integrator holds while the demand saturates (anti-windup).
The assist motor's top speed caps the column rate at `rate_limit_rad_s`. Coulomb friction sticks: at rest the column stays put while the other torques
are within T_c. Semi-implicit Euler with the damping implicit, in substeps of at
most MAX_SUBSTEP_S within each physics step (the load held over the physics step),
so the column's own motion (about 6.5 Hz, damping ratio 0.4) does not depend on
the physics rate.

What this makes of the tracking error, beyond the dead time: a step of the
reference is followed at the top rate min(rate_limit, (T_max / (1 - assist) - T_c - T_load) / b),
then settles with the loop's bandwidth (a lag of about b (1 - assist) / kp); a
cornering load T_load deflects the column by about T_load (1 - assist) / kp (the
compliance of the loop; with ki > 0 the integrator removes it over about kp / ki
seconds, the default ki = 0 keeps it, as a column EPS's angle loop without an
integrator does); Coulomb friction leaves a dead band of T_c (1 - assist) / kp.
All are deterministic functions of the reference history and of the load, that
is of speed and cornering.
"""
from __future__ import annotations

import math

from simcar.config import ActuatorParams, VehicleParams

STICK_RATE_RAD_S = 1e-3
"""Below this column rate, Coulomb friction may hold the column at rest."""
MAX_SUBSTEP_S = 1.0 / 1920.0
"""Longest integration step of the column (s): a physics step is cut into as many equal substeps as
keep each at or below it (24 at the default 80 Hz), so the column's motion does not depend on the physics rate."""


class EpsColumn:
    """The steering column with its EPS position loop; `step` advances one physics step of `dt_s`."""

    def __init__(self, actuator: ActuatorParams, vehicle: VehicleParams, dt_s: float) -> None:
        self.dt_s = float(dt_s)
        self.substeps = max(1, math.ceil(self.dt_s / MAX_SUBSTEP_S - 1e-9))
        """Integration substeps per physics step."""
        self._h = self.dt_s / self.substeps
        self._j = float(actuator.eps_column_inertia_kg_m2)
        self._b = float(actuator.eps_damping_nms_rad)
        self._tc = float(actuator.eps_coulomb_friction_nm)
        self._tmax = float(actuator.eps_max_torque_nm)
        self._kp, self._ki, self._kd = (float(actuator.eps_kp_nm_rad), float(actuator.eps_ki_nm_rad_s),
                                        float(actuator.eps_kd_nms_rad))
        self._boost = 1.0 / (1.0 - float(vehicle.power_assist_ratio))
        self._max_angle = float(actuator.max_swa_rad)
        self._max_rate = float(actuator.rate_limit_rad_s)
        self._load_per_n = float(vehicle.trail_m) / float(vehicle.steering_ratio)
        self.reset(0.0)

    def reset(self, angle_rad: float = 0.0) -> None:
        """At rest at `angle_rad`, integrator empty."""
        self.angle_rad = float(angle_rad)
        self.rate_rad_s = 0.0
        self.torque_nm = 0.0
        self._integral = 0.0

    def step(self, reference_rad: float, front_lateral_force_n: float) -> float:
        """One physics step towards `reference_rad` against the aligning moment of the front axle's
        lateral force (N, + left) at the constant trail; returns the column angle (rad) at the step's end."""
        return self.step_against(reference_rad, self._load_per_n * front_lateral_force_n)

    def step_against(self, reference_rad: float, load_nm: float, extra_friction_nm: float = 0.0) -> float:
        """`step` against a column load `load_nm` (N m at the steering wheel, + turning the column
        back towards negative angles) and `extra_friction_nm` more Coulomb friction (the tyres'
        parking scrub, at the steering wheel)."""
        theta, omega = self.angle_rad, self.rate_rad_s
        for _ in range(self.substeps):
            theta, omega = self._substep(theta, omega, reference_rad, load_nm, self._tc + extra_friction_nm)
        self.angle_rad, self.rate_rad_s = theta, omega
        return theta

    def _substep(self, theta: float, omega: float, reference_rad: float, load_nm: float,
                 tc: float) -> tuple[float, float]:
        """(angle, rate) after one integration substep of self._h seconds."""
        dt = self._h
        err = reference_rad - theta
        demand = self._kp * err + self._ki * self._integral - self._kd * omega
        tmax = self._tmax
        if demand > tmax:
            demand = tmax
        elif demand < -tmax:
            demand = -tmax
        else:
            self._integral += err * dt
        self.torque_nm = demand
        drive = demand * self._boost - load_nm
        if -STICK_RATE_RAD_S < omega < STICK_RATE_RAD_S and -tc <= drive - self._b * omega <= tc:
            omega = 0.0
        else:
            friction = tc if (omega > 0.0 or (omega == 0.0 and drive > 0.0)) else -tc
            new = (omega + dt * (drive - friction) / self._j) / (1.0 + dt * self._b / self._j)
            # friction stops the column; it does not reverse it
            omega = 0.0 if new * omega < 0.0 else new
            if omega > self._max_rate:
                omega = self._max_rate
            elif omega < -self._max_rate:
                omega = -self._max_rate
        theta += omega * dt
        lim = self._max_angle
        if theta > lim or theta < -lim:
            theta = lim if theta > 0 else -lim
            omega = 0.0
        return theta, omega
