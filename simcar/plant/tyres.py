"""Tyre force model: lateral force from slip (Fiala brush model), combined slip, relaxation length.

Pure functions, no PyBullet. Units: N, rad, m, s. Sign convention: a positive slip
angle alpha = atan(v_lateral / |v_longitudinal|) (the contact patch moving towards
the wheel's +y, its left) gives a positive force magnitude `F`; the tyre pushes the
wheel the other way, along -y, with `F`.

- Fiala's brush model with a parabolic pressure distribution (Fiala 1954; in
  Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., sec. 3.2.3, and Rajamani,
  *Vehicle Dynamics and Control*, 2nd ed., sec. 13.5): linear in tan(alpha) with
  slope C near zero, rising progressively to mu Fz at the sliding slip
  angle atan(3 mu Fz / C) and staying there (full sliding).
- Combined slip by the friction circle: the longitudinal force Fx the contact
  carries leaves sqrt((mu Fz)^2 - Fx^2) for the lateral force.
- Relaxation length sigma: the lateral deflection y of the contact patch obeys
  dy/dt = v_lateral - |v_longitudinal| y / sigma and alpha = atan(y / sigma)
  (Pacejka, sec. 7.2), integrated implicitly, so the force builds up over
  about sigma of travel and stays stable down to standstill, where the tyre
  acts as a lateral spring of stiffness C / sigma.
"""
from __future__ import annotations

import math

from simcar.constants import GRAVITY_M_S2


def fiala_lateral_force_n(alpha_rad: float, cornering_stiffness_n_rad: float, max_force_n: float) -> float:
    """Lateral force magnitude (N, sign of alpha) of one tyre at slip angle `alpha_rad`.

    `max_force_n` is the grip left for the lateral force (mu Fz, or less under
    combined slip); <= 0 gives no force (a lifted wheel).
    """
    if max_force_n <= 0.0:
        return 0.0
    c = cornering_stiffness_n_rad
    t = math.tan(alpha_rad)
    x = abs(t) * c / (3.0 * max_force_n)   # 1 at the sliding slip angle
    if x >= 1.0:
        return math.copysign(max_force_n, alpha_rad)
    return c * t * (1.0 - x + x * x / 3.0)


def lateral_grip_n(mu: float, normal_load_n: float, longitudinal_force_n: float) -> float:
    """Friction circle: the lateral force still available when the contact carries Fx (N)."""
    total = mu * max(normal_load_n, 0.0)
    rest = total * total - longitudinal_force_n * longitudinal_force_n
    return math.sqrt(rest) if rest > 0.0 else 0.0


def relax_deflection_m(deflection_m: float, v_lateral_m_s: float, v_longitudinal_m_s: float,
                       relaxation_length_m: float, dt_s: float) -> float:
    """The contact patch's lateral deflection after `dt_s` (implicit Euler of the relaxation ODE)."""
    return (deflection_m + v_lateral_m_s * dt_s) / (1.0 + abs(v_longitudinal_m_s) * dt_s / relaxation_length_m)


def axle_loads_n(mass_kg: float, wheelbase_m: float, com_from_rear_axle_m: float,
                 gravity_m_s2: float = GRAVITY_M_S2) -> tuple[float, float]:
    """Static (front, rear) axle loads (N) of a car whose centre of mass is `com_from_rear_axle_m`
    ahead of the rear axle."""
    w = mass_kg * gravity_m_s2
    front = w * com_from_rear_axle_m / wheelbase_m
    return front, w - front


def understeer_gradient_rad_per_m_s2(mass_kg: float, wheelbase_m: float, com_from_rear_axle_m: float,
                                     front_axle_stiffness_n_rad: float, rear_axle_stiffness_n_rad: float) -> float:
    """Linear single-track understeer gradient K = m / L (l_r / C_f - l_f / C_r) (rad per m/s^2),
    with axle-total cornering stiffnesses: delta = L / R + K a_y (Rajamani, eq. 3.14)."""
    l_r = com_from_rear_axle_m
    l_f = wheelbase_m - l_r
    return mass_kg / wheelbase_m * (l_r / front_axle_stiffness_n_rad - l_f / rear_axle_stiffness_n_rad)
