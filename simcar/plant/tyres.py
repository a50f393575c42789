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
  (Pacejka, sec. 7.2), integrated exactly over a step (speeds held), so the
  force builds up over about sigma of travel whatever the step and stays stable
  down to standstill, where the tyre acts as a lateral spring of stiffness C / sigma.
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
    return fiala_force_and_sliding_n(math.tan(alpha_rad), cornering_stiffness_n_rad, max_force_n)[0]


def fiala_force_and_sliding_n(tan_alpha: float, cornering_stiffness_n_rad: float,
                              max_force_n: float) -> tuple[float, float]:
    """Fiala's force (N, sign of tan alpha) at tan(alpha) with `max_force_n` > 0 of grip, and the sliding
    share x = |tan alpha| C / (3 F_max) (1 at the sliding slip angle, where the force saturates): the law
    both cars' tyres call each physics step (the relaxation length gives tan alpha = y / sigma)."""
    c = cornering_stiffness_n_rad
    x = abs(tan_alpha) * c / (3.0 * max_force_n)
    if x >= 1.0:
        return math.copysign(max_force_n, tan_alpha), x
    return c * tan_alpha * (1.0 - x + x * x / 3.0), x


def lateral_grip_n(mu: float, normal_load_n: float, longitudinal_force_n: float) -> float:
    """Friction circle: the lateral force still available when the contact carries Fx (N)."""
    total = mu * max(normal_load_n, 0.0)
    rest = total * total - longitudinal_force_n * longitudinal_force_n
    return math.sqrt(rest) if rest > 0.0 else 0.0


def relax_deflection_m(deflection_m: float, v_lateral_m_s: float, v_longitudinal_m_s: float,
                       relaxation_length_m: float, dt_s: float) -> float:
    """The contact patch's lateral deflection after `dt_s` with both speeds held: the exact solution
    of the linear relaxation ODE (an exponential approach to sigma v_lat / |v_lon|), so the tyre's
    lag does not depend on the step."""
    rate = abs(v_longitudinal_m_s) / relaxation_length_m
    if rate * dt_s < 1e-9:
        return deflection_m + v_lateral_m_s * dt_s
    keep = math.exp(-rate * dt_s)
    return deflection_m * keep + v_lateral_m_s * (1.0 - keep) / rate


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


LOW_SPEED_BLEND_M_S = (1.0, 3.0)
"""Below the first speed the raycast car's tyre is a damped spring; above the second, the slip model
alone; linear in between (as Chrono's TMeasy and Pac02 tyres blend between about 1 and 3 m/s)."""
LOW_SPEED_DAMPING_RATIO = 1.0
"""The damped spring's damping, as a share of critical for the corner's mass on the tyre's lateral
stiffness C / sigma: a sideways push at a standstill dies out instead of ringing."""
SCRUB_FADE_M_S = 1.0
"""The parking scrub torque fades out linearly up to this speed, as the rolling patch stops scrubbing."""
CONTACT_PATCH_RADIUS_M = 0.06
"""Radius of a circle of the front tyre's contact patch area (a 205-225 mm tyre's ~0.011 m^2)."""


def load_cornering_stiffness_n_rad(normal_load_n: float, nominal_stiffness_n_rad: float, nominal_load_n: float,
                                   peak_load_ratio: float) -> float:
    """One tyre's cornering stiffness at `normal_load_n` (N/rad): Pacejka's c1 sin(2 atan(Fz / c2)),
    c2 = `peak_load_ratio` x the nominal load (where it peaks), scaled to the nominal stiffness at
    the nominal load (Magic Formula K_y, Pacejka, Tire and Vehicle Dynamics, 3rd ed., sec. 4.3.2)."""
    if normal_load_n <= 0.0:
        return 0.0
    c2 = peak_load_ratio * nominal_load_n
    return nominal_stiffness_n_rad * math.sin(2.0 * math.atan(normal_load_n / c2)) / math.sin(
        2.0 * math.atan(1.0 / peak_load_ratio))


def pneumatic_trail_m(nominal_trail_m: float, sliding_share: float) -> float:
    """Fiala's pneumatic trail at `sliding_share` x = |tan alpha| C / (3 F_max) (1 at full sliding):
    t0 (1 - x)^3 / (1 - x + x^2 / 3), the aligning moment's arm shrinking to 0 as the patch slides
    (Pacejka, sec. 3.2.3)."""
    if sliding_share >= 1.0:
        return 0.0
    x = sliding_share
    return nominal_trail_m * (1.0 - x) ** 3 / (1.0 - x + x * x / 3.0)


def low_speed_weight(speed_m_s: float) -> float:
    """1 below LOW_SPEED_BLEND_M_S[0], 0 above [1], linear in between."""
    lo, hi = LOW_SPEED_BLEND_M_S
    s = abs(speed_m_s)
    return 1.0 if s <= lo else 0.0 if s >= hi else (hi - s) / (hi - lo)


def parking_scrub_torque_nm(mu: float, normal_load_n: float, speed_m_s: float) -> float:
    """The Coulomb torque (N m, about the steering axis) that turning a tyre on the spot costs: a
    uniformly loaded circular patch of radius a gives (2 / 3) mu Fz a; it fades out by SCRUB_FADE_M_S."""
    fade = 1.0 - abs(speed_m_s) / SCRUB_FADE_M_S
    if fade <= 0.0 or normal_load_n <= 0.0:
        return 0.0
    return 2.0 / 3.0 * mu * normal_load_n * CONTACT_PATCH_RADIUS_M * fade
