"""Physical constants shared by every layer (SI units)."""

GRAVITY_M_S2 = 9.81
"""Gravitational acceleration (m/s^2): PyBullet's world, the tyres' static loads, an IMU's reading at rest."""
