"""The state estimator the controllers read: an extended Kalman filter at the 20 Hz control rate.

State s = [x, y, yaw, vy, r, b_g]: the rear-axle position (m) and heading (rad) in the world, the
lateral velocity of the centre of mass (m/s, vehicle frame), the yaw rate (rad/s) and the gyro's
bias (rad/s); with `side_force` (`[sensors] estimate_side_force`) a seventh, a_d: a lateral acceleration
that the tyres do not explain (a side wind, a crossfall; m/s^2, a random walk), added to vy'. Without it
a steady side force biases vy, which only the model gives (15 m/s of crosswind: 0.03 m/s, 4 cm of pose). Inputs per tick: the longitudinal speed from the rear wheel speeds (m/s) and the
road-wheel angle from the measured steering-wheel angle (rad). Process: the rear axle moves with
(vx, vy - l_r r) in the vehicle frame; (vy, r) follow the linear single-track model of the car the
controllers were told (Rajamani, Vehicle Dynamics and Control, eq. 2.31), discretised exactly per
tick; the bias is a random walk. Measurements: the gyro (r + b_g) each tick; the GNSS/INS pose when
a fix arrives, `latency` ticks old, fused at the tick it belongs to and the state rolled forward
again through the stored inputs and gyro readings (as Autoware's ekf_localizer compensates its
pose delay); a pose whose innovation lies beyond a chi-square gate (3 dof, 99.9 %) is rejected, until
GATE_RESET_TICKS fixes in a row have been.

No production car measures vy: here it is estimated from the model and the pose. Pure NumPy.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from simcar.matrix_exp import expm_small
from simcar.sensing.sensors import Measurement, SensorSpec

X, Y, YAW, VY, R, BG, AD = range(7)
MIN_SPEED_M_S = 1.0
"""Below this the tyre model is evaluated at this speed (its terms divide by the speed)."""
POSE_GATE_CHI2 = 16.27
"""Chi-square value of 3 degrees of freedom at 99.9 %: a pose innovation beyond it is rejected."""
GATE_RESET_TICKS = 30
"""After this many fixes in a row rejected (1.5 s), the next is taken whatever its innovation, with the
pose's uncertainty widened to it: after an outage the dead-reckoned estimate may have drifted further
than its covariance admits, and a gate that never reopens would leave it lost."""
PROCESS_STD = {"x": 0.003, "y": 0.003, "yaw": 2e-4, "vy": 0.03, "r": 0.01, "b_g": 2e-5}
"""Per-tick process noise std of each state (m, rad, m/s, rad/s): what the nominal model misses."""
SIDE_FORCE_PROCESS_STD_M_S2 = 0.03
"""Per-tick random-walk std of the side-force state a_d (m/s^2): gusts of 2 s change it by ~0.1 m/s^2."""


class ToldCar(Protocol):
    """The car as the estimator is told it (the controllers' identified model,
    simcar.control.lateral_model.CarModel; SI units, axle cornering stiffnesses)."""

    mass_kg: float
    yaw_inertia_kg_m2: float
    lf_m: float
    lr_m: float
    cf_n_rad: float
    cr_n_rad: float
    steering_ratio: float


@dataclass
class Estimate:
    """What the controllers read: pose at the rear axle, body-frame velocities (rear axle), yaw rate."""

    x_m: float
    y_m: float
    yaw_rad: float
    vx_m_s: float
    vy_m_s: float
    yaw_rate_rad_s: float
    pose_rejected: bool = False


class StateEstimator:
    """The EKF of the module docstring for sensors `spec` at control period `period_s`; `update` once per tick."""

    def __init__(self, model: ToldCar, spec: SensorSpec, period_s: float, latency_ticks: int,
                 side_force: bool = False) -> None:
        self.model, self.period_s, self.latency_ticks = model, period_s, latency_ticks
        self.n = n = 7 if side_force else 6
        pos = spec.pose_drift_std_m ** 2 + spec.pose_white_std_m ** 2
        head = spec.heading_drift_std_rad ** 2 + spec.heading_white_std_rad ** 2
        self._r_pose = np.diag([max(pos, 1e-8), max(pos, 1e-8), max(head, 1e-10)])
        self._r_gyro = max(spec.gyro_white_std_rad_s ** 2, 1e-10)
        extra = [SIDE_FORCE_PROCESS_STD_M_S2] if side_force else []
        self._q = np.diag(np.array(list(PROCESS_STD.values()) + extra) ** 2)
        self._p0 = np.diag([pos + 1e-4, pos + 1e-4, head + 1e-6, 0.05 ** 2, 0.01 ** 2,
                            max(spec.gyro_bias_std_rad_s, 1e-4) ** 2] + [0.3 ** 2] * (n - 6))
        self._s: np.ndarray | None = None
        self._p = self._p0.copy()
        self._history: deque = deque(maxlen=latency_ticks + 1)
        """(state, covariance, input, gyro) after each of the last ticks, oldest first."""
        self._inputs: tuple[float, float] | None = None
        self.rejected_poses = 0
        self._rejected_in_a_row = 0

    def _propagate(self, s: np.ndarray, p: np.ndarray, vx: float, delta: float) -> tuple[np.ndarray, np.ndarray]:
        """One tick of the process model from (s, p) with inputs vx (m/s) and delta (rad)."""
        m, t = self.model, self.period_s
        v = max(abs(vx), MIN_SPEED_M_S)
        cf, cr, lf, lr = m.cf_n_rad, m.cr_n_rad, m.lf_m, m.lr_m
        a = np.array([[-(cf + cr) / (m.mass_kg * v), (cr * lr - cf * lf) / (m.mass_kg * v) - v, cf / m.mass_kg],
                      [(cr * lr - cf * lf) / (m.yaw_inertia_kg_m2 * v),
                       -(cf * lf * lf + cr * lr * lr) / (m.yaw_inertia_kg_m2 * v), cf * lf / m.yaw_inertia_kg_m2],
                      [0.0, 0.0, 0.0]])
        side = self.n > AD
        if side:   # a_d, held over the tick, a fourth input of the [vy, r] block
            a = np.pad(a, ((0, 1), (0, 1)))
            a[0, 3] = 1.0
        ad = expm_small(a * t)   # the input held over the tick: [vy, r, delta] augmented
        vy0, r0 = s[VY], s[R]
        vy1 = ad[0, 0] * vy0 + ad[0, 1] * r0 + ad[0, 2] * delta
        r1 = ad[1, 0] * vy0 + ad[1, 1] * r0 + ad[1, 2] * delta
        if side:
            vy1 += ad[0, 3] * s[AD]
            r1 += ad[1, 3] * s[AD]
        yaw_mid = s[YAW] + 0.25 * t * (r0 + r1)
        vlat = 0.5 * (vy0 + vy1) - lr * 0.5 * (r0 + r1)
        c, sn = math.cos(yaw_mid), math.sin(yaw_mid)
        new = s.copy()
        new[X] += t * (vx * c - vlat * sn)
        new[Y] += t * (vx * sn + vlat * c)
        new[YAW] += 0.5 * t * (r0 + r1)
        new[VY], new[R] = vy1, r1
        f = np.eye(self.n)
        f[VY, VY], f[VY, R], f[R, VY], f[R, R] = ad[0, 0], ad[0, 1], ad[1, 0], ad[1, 1]
        if side:
            f[VY, AD], f[R, AD] = ad[0, 3], ad[1, 3]
        f[X, YAW] = t * (-vx * sn - vlat * c)
        f[Y, YAW] = t * (vx * c - vlat * sn)
        f[X, VY], f[Y, VY] = -t * sn, t * c
        f[X, R], f[Y, R] = t * lr * sn, -t * lr * c
        f[YAW, R] = t
        return new, f @ p @ f.T + self._q

    def _fuse_gyro(self, s: np.ndarray, p: np.ndarray, gyro: float) -> tuple[np.ndarray, np.ndarray]:
        """(state, covariance) after the gyro's reading (NaN: a stale report, not fused)."""
        if math.isnan(gyro):
            return s, p
        h = np.zeros(self.n)
        h[R] = h[BG] = 1.0
        innovation = gyro - (s[R] + s[BG])
        ph = p @ h
        k = ph / (h @ ph + self._r_gyro)
        return s + k * innovation, p - np.outer(k, ph)

    def _fuse_pose(self, s: np.ndarray, p: np.ndarray, pose: tuple[float, float, float], force: bool = False):
        """(state, covariance, accepted) after fusing a pose fix; `force` takes it past the gate, the
        pose's uncertainty widened to its innovation first."""
        innovation = np.array([pose[0] - s[X], pose[1] - s[Y], (pose[2] - s[YAW] + math.pi) % (2 * math.pi) - math.pi])
        if force:
            p = p.copy()
            p[:3, :3] += np.diag(innovation ** 2)
        s_cov = p[:3, :3] + self._r_pose
        inv = np.linalg.inv(s_cov)
        if not force and innovation @ inv @ innovation > POSE_GATE_CHI2:
            return s, p, False
        k = p[:, :3] @ inv
        return s + k @ innovation, p - k @ p[:3, :], True

    def update(self, meas: Measurement, swa_rad: float, vx_m_s: float) -> Estimate:
        """The estimate at this tick from its measurement, the measured steering-wheel angle (rad) and the
        wheel-speed longitudinal speed (m/s)."""
        delta = swa_rad / self.model.steering_ratio
        gyro = meas.yaw_rate_rad_s if meas.reports_fresh else math.nan
        if self._s is None:   # the first fix: start there, at rest laterally
            self._s = np.array([meas.x_m, meas.y_m, meas.yaw_rad, 0.0, meas.yaw_rate_rad_s] + [0.0] * (self.n - 5))
            self._history.append((self._s.copy(), self._p.copy(), (vx_m_s, delta), meas.yaw_rate_rad_s))
            self._inputs = (vx_m_s, delta)
            return self._estimate(vx_m_s)
        s, p = self._propagate(self._s, self._p, *self._inputs)
        s, p = self._fuse_gyro(s, p, gyro)
        self._history.append((s, p, (vx_m_s, delta), gyro))
        rejected = False
        if meas.pose_fresh:
            lag = min(meas.pose_age_ticks, len(self._history) - 1)
            index = len(self._history) - 1 - lag
            s0, p0, _, _ = self._history[index]
            s0, p0, accepted = self._fuse_pose(s0, p0, (meas.x_m, meas.y_m, meas.yaw_rad),
                                               force=self._rejected_in_a_row >= GATE_RESET_TICKS)
            rejected = not accepted
            self.rejected_poses += rejected
            self._rejected_in_a_row = self._rejected_in_a_row + 1 if rejected else 0
            if accepted:   # roll forward again to now through the stored inputs and gyro readings
                self._history[index] = (s0, p0, self._history[index][2], self._history[index][3])
                for j in range(index + 1, len(self._history)):
                    s0, p0 = self._propagate(s0, p0, *self._history[j - 1][2])
                    s0, p0 = self._fuse_gyro(s0, p0, self._history[j][3])
                    self._history[j] = (s0, p0, self._history[j][2], self._history[j][3])
                s, p = s0, p0
        self._s, self._p, self._inputs = s, p, (vx_m_s, delta)
        return self._estimate(vx_m_s, rejected)

    def _estimate(self, vx_m_s: float, rejected: bool = False) -> Estimate:
        s = self._s
        return Estimate(float(s[X]), float(s[Y]), float(s[YAW]), vx_m_s, float(s[VY] - self.model.lr_m * s[R]),
                        float(s[R]), rejected)

    @property
    def side_acceleration_m_s2(self) -> float:
        """The side-force state a_d now (m/s^2; 0 without one)."""
        return float(self._s[AD]) if self._s is not None and self.n > AD else 0.0

    @property
    def position_std_m(self) -> float:
        """The filter's own 1-sigma horizontal position uncertainty now (m)."""
        return float(math.sqrt(0.5 * (self._p[X, X] + self._p[Y, Y])))
