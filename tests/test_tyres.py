"""The tyre force model (simcar.plant.tyres): linear slope, saturation, combined slip, relaxation."""
import math

import pytest

from simcar.plant.tyres import (axle_loads_n, fiala_lateral_force_n, lateral_grip_n, relax_deflection_m,
                                understeer_gradient_rad_per_m_s2)

C = 6.0e4      # one tyre, N/rad
FZ = 4200.0    # N
MU = 1.0


def test_linear_range_slope_is_the_cornering_stiffness():
    for alpha in (1e-4, -1e-4):
        assert fiala_lateral_force_n(alpha, C, MU * FZ) / alpha == pytest.approx(C, rel=2e-3)
    assert fiala_lateral_force_n(1e-2, C, MU * FZ) / 1e-2 < 0.96 * C   # bending over by 1e-2 rad


def test_force_saturates_at_mu_fz_from_the_sliding_slip_angle_on_and_is_odd():
    sliding = math.atan(3 * MU * FZ / C)
    assert fiala_lateral_force_n(sliding, C, MU * FZ) == pytest.approx(MU * FZ)
    for alpha in (sliding * 1.01, 0.5, 1.2):
        assert fiala_lateral_force_n(alpha, C, MU * FZ) == MU * FZ
        assert fiala_lateral_force_n(-alpha, C, MU * FZ) == -MU * FZ
    # progressive: monotonic, below the linear force, never above mu Fz
    alphas = [i * sliding / 50 for i in range(1, 51)]
    forces = [fiala_lateral_force_n(a, C, MU * FZ) for a in alphas]
    assert all(b > a for a, b in zip(forces, forces[1:]))
    assert all(f < C * math.tan(a) for a, f in zip(alphas, forces))
    # half the grip is reached well before half the sliding angle (the curve bends over)
    assert fiala_lateral_force_n(sliding / 4, C, MU * FZ) > 0.5 * MU * FZ


def test_combined_slip_the_longitudinal_force_takes_grip_from_the_lateral():
    assert lateral_grip_n(MU, FZ, 0.0) == pytest.approx(MU * FZ)
    assert lateral_grip_n(MU, FZ, 0.6 * FZ) == pytest.approx(0.8 * FZ)
    assert lateral_grip_n(MU, FZ, 1.2 * FZ) == 0.0
    assert lateral_grip_n(MU, -10.0, 0.0) == 0.0          # a lifted wheel
    assert fiala_lateral_force_n(0.3, C, lateral_grip_n(MU, FZ, 0.6 * FZ)) == pytest.approx(0.8 * FZ)
    assert fiala_lateral_force_n(0.3, C, 0.0) == 0.0


def test_relaxation_length_builds_the_slip_over_about_sigma_of_travel():
    sigma, v, dt = 0.4, 10.0, 1 / 4800
    alpha = 0.02
    y, travelled = 0.0, 0.0
    while y / sigma < (1 - math.exp(-1)) * alpha:
        y = relax_deflection_m(y, v * math.tan(alpha), v, sigma, dt)
        travelled += v * dt
    assert travelled == pytest.approx(sigma, rel=0.1)
    for _ in range(20000):
        y = relax_deflection_m(y, v * math.tan(alpha), v, sigma, dt)
    assert y / sigma == pytest.approx(math.tan(alpha), rel=1e-6)
    # at a standstill the deflection follows the lateral motion (a spring), and stays finite
    assert relax_deflection_m(0.01, 0.1, 0.0, sigma, dt) == pytest.approx(0.01 + 0.1 * dt)


def test_axle_loads_and_the_linear_understeer_gradient():
    front, rear = axle_loads_n(1736.0, 2.85, 1.62, 9.81)
    assert front + rear == pytest.approx(1736.0 * 9.81)
    assert front / (front + rear) == pytest.approx(1.62 / 2.85)
    k = understeer_gradient_rad_per_m_s2(1736.0, 2.85, 1.62, 1.2e5, 1.4e5)
    assert math.degrees(k) * 9.81 == pytest.approx(1.614, abs=0.005)   # understeer
    assert understeer_gradient_rad_per_m_s2(1736.0, 2.85, 1.62, 1.2e5, 6.0e4) < 0   # oversteer


def test_cornering_stiffness_is_nominal_at_the_static_load_and_loses_more_than_it_gains_under_transfer():
    from simcar.plant.tyres import load_cornering_stiffness_n_rad as k
    assert k(4800.0, 6e4, 4800.0, 2.0) == pytest.approx(6e4)
    assert k(0.0, 6e4, 4800.0, 2.0) == 0.0
    assert k(4800.0 + 1500.0, 6e4, 4800.0, 2.0) + k(4800.0 - 1500.0, 6e4, 4800.0, 2.0) < 2 * 6e4
    assert k(2 * 4800.0, 6e4, 4800.0, 2.0) > k(2.5 * 4800.0, 6e4, 4800.0, 2.0)   # peaks at c2 = 2 Fz0


def test_pneumatic_trail_shrinks_to_zero_at_full_sliding():
    from simcar.plant.tyres import pneumatic_trail_m
    trails = [pneumatic_trail_m(0.03, x) for x in (0.0, 0.25, 0.5, 0.75, 1.0, 1.5)]
    assert trails[0] == pytest.approx(0.03) and trails[-2:] == [0.0, 0.0]
    assert all(a > b for a, b in zip(trails[:4], trails[1:5]))


def test_low_speed_blend_and_parking_scrub_fade_with_speed():
    from simcar.plant.tyres import low_speed_weight, parking_scrub_torque_nm
    assert [low_speed_weight(v) for v in (0.0, -1.0, 2.0, 3.0, 10.0)] == [1.0, 1.0, 0.5, 0.0, 0.0]
    assert parking_scrub_torque_nm(1.0, 4800.0, 0.0) == pytest.approx(2 / 3 * 4800.0 * 0.06)
    assert parking_scrub_torque_nm(1.0, 4800.0, 0.5) == pytest.approx(0.5 * 2 / 3 * 4800.0 * 0.06)
    assert parking_scrub_torque_nm(1.0, 4800.0, 1.0) == 0.0


def test_the_sliding_share_is_one_where_the_force_saturates_and_the_pneumatic_trail_vanishes():
    from simcar.plant.tyres import fiala_force_and_sliding_n, pneumatic_trail_m
    sliding_tan = 3.0 * MU * FZ / C
    for t in (0.25 * sliding_tan, 0.5 * sliding_tan, sliding_tan, 2.0 * sliding_tan):
        f, x = fiala_force_and_sliding_n(t, C, MU * FZ)
        assert x == pytest.approx(t / sliding_tan)
        assert f == pytest.approx(fiala_lateral_force_n(math.atan(t), C, MU * FZ))
    assert fiala_force_and_sliding_n(-sliding_tan, C, MU * FZ)[0] == -MU * FZ
    assert pneumatic_trail_m(0.03, fiala_force_and_sliding_n(sliding_tan, C, MU * FZ)[1]) == 0.0
