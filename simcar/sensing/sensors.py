"""The car's sensors, sampled once per 20 Hz control tick: the plant's true state in, a `Measurement` out.

- GNSS/INS pose (rear-axle position and heading): a first-order Gauss-Markov drift plus white noise
  per axis, an output rate with hold (a fix newer than the last is flagged `pose_fresh`) and a
  latency in whole ticks (the pose reported at tick k is the truth of tick k - latency);
- IMU at the centre of mass: gyro (yaw rate) and accelerometer (specific force, gravity included as
  a real one sees it) with white noise and a per-run bias;
- wheel speeds: white noise and a per-run tyre-radius scale error;
- steering-angle sensor: a per-run centre offset (its white noise is the actuator's
  `measurement_noise_std_rad`, applied where the angle is read).

Every random draw comes from the generator handed in; the per-run biases are drawn once, at
construction. With the `ideal` preset every error is zero and the measurement is the truth.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from simcar.errors import SimcarError


@dataclass(frozen=True)
class SensorSpec:
    """One sensor set's error figures (SI units; angles in rad; stds are 1 sigma per 20 Hz sample)."""

    pose_drift_std_m: float = 0.0
    """Std of the Gauss-Markov drift of each horizontal position axis (m)."""
    pose_drift_time_s: float = 2.0
    """Correlation time of the position and heading drift (s)."""
    pose_white_std_m: float = 0.0
    heading_drift_std_rad: float = 0.0
    heading_white_std_rad: float = 0.0
    pose_rate_hz: float = 100.0
    """Pose output rate; below the control rate the last fix is held."""
    pose_latency_s: float = 0.0
    """Age of the pose when it reaches the controllers (GNSS/INS output, driver and bus), whole ticks."""
    gyro_white_std_rad_s: float = 0.0
    gyro_bias_std_rad_s: float = 0.0
    """Std of the per-run gyro bias (turn-on bias left after the INS's alignment)."""
    accel_white_std_m_s2: float = 0.0
    accel_bias_std_m_s2: float = 0.0
    wheel_speed_white_std_m_s: float = 0.0
    """White noise of each wheel's speed at the rim (m/s)."""
    wheel_radius_scale_std: float = 0.0
    """Std of the per-run error of the tyre radius the wheel speeds are scaled with (pressure, wear)."""
    steering_offset_std_rad: float = 0.0
    """Std of the per-run centre offset of the steering-angle sensor (at the steering wheel)."""


PRESETS: dict[str, SensorSpec] = {
    "ideal": SensorSpec(),
    # RTK GNSS + tactical INS as research MKZs carry it (OxTS RT3000 v3: 0.01 m RTK position, 0.1 deg
    # heading; NovAtel SPAN CPT7: 0.01 m + 1 ppm, 0.03 deg), its output through ROS to the planner one
    # 50 ms tick late; the IMU figures are an MEMS-grade unit's per 20 Hz sample (Xsens MTi-630:
    # 0.007 deg/s/sqrt(Hz) gyro density, 10 deg/h in-run bias; 60 ug/sqrt(Hz) accelerometer); the
    # drift and white figures are the ones probed on the DLC (1.5 cm over ~2 s plus 3 mm white; heading
    # 0.1 deg drift plus 0.02 deg white; yaw rate 0.1 deg/s white). Wheel speeds: Dataspeed dbw_mkz
    # reports (0.01 rad/s resolution) and a 0.5 % radius error; steering sensor centre within 0.3 deg.
    "rtk_ins": SensorSpec(pose_drift_std_m=0.015, pose_drift_time_s=2.0, pose_white_std_m=0.003,
                          heading_drift_std_rad=math.radians(0.1), heading_white_std_rad=math.radians(0.02),
                          pose_rate_hz=100.0, pose_latency_s=0.05,
                          gyro_white_std_rad_s=math.radians(0.1), gyro_bias_std_rad_s=math.radians(0.05),
                          accel_white_std_m_s2=0.02, accel_bias_std_m_s2=0.02,
                          wheel_speed_white_std_m_s=0.02, wheel_radius_scale_std=0.005,
                          steering_offset_std_rad=math.radians(0.3)),
    # A single-antenna GNSS receiver with RTK float / SBAS and an automotive MEMS IMU (u-blox ZED-F9R:
    # 0.2 m CEP position without a fixed RTK solution, heading from the fused IMU to ~0.5 deg, 10 Hz
    # fix rate; Bosch SMI230-class gyro 0.3 deg/s noise, 0.5 deg/s turn-on bias); its fix 100 ms old.
    "gnss_mems": SensorSpec(pose_drift_std_m=0.2, pose_drift_time_s=10.0, pose_white_std_m=0.05,
                            heading_drift_std_rad=math.radians(0.5), heading_white_std_rad=math.radians(0.2),
                            pose_rate_hz=10.0, pose_latency_s=0.1,
                            gyro_white_std_rad_s=math.radians(0.3), gyro_bias_std_rad_s=math.radians(0.5),
                            accel_white_std_m_s2=0.05, accel_bias_std_m_s2=0.1,
                            wheel_speed_white_std_m_s=0.03, wheel_radius_scale_std=0.01,
                            steering_offset_std_rad=math.radians(0.5)),
}
"""The `[sensors] preset` names and their figures."""


def sensor_spec(preset: str, noise_scale: float = 1.0) -> SensorSpec:
    """The preset's figures, every std multiplied by `noise_scale` (rates, times and latency kept)."""
    if preset not in PRESETS:
        raise SimcarError(f"unknown sensor preset {preset!r}; choose one of {', '.join(PRESETS)}")
    spec = PRESETS[preset]
    scaled = {f: getattr(spec, f) * noise_scale for f in spec.__dataclass_fields__ if "std" in f}
    return replace(spec, **scaled)


@dataclass
class Measurement:
    """What the sensors report at one tick (vehicle frame at the rear axle, rates in the vehicle frame)."""

    x_m: float
    y_m: float
    yaw_rad: float
    pose_fresh: bool
    """A new pose fix arrived this tick (else the last one is held)."""
    pose_age_ticks: int
    """How many ticks old the pose is (its latency)."""
    yaw_rate_rad_s: float
    specific_force_m_s2: tuple[float, float, float]
    wheel_speed_rad_s: tuple[float, float, float, float]
    steering_offset_rad: float
    """The steering sensor's centre offset (added to the angle where it is read)."""
    reports_fresh: bool = True
    """The CAN reports (yaw rate, wheel speeds) are new this tick; stale ones repeat the last, which a car
    tells from their unchanged time stamps."""


class Sensors:
    """The sensor set of `spec`, sampled once per control period `period_s` by `measure`, on a car with
    wheels of `wheel_radius_m`."""

    def __init__(self, spec: SensorSpec, period_s: float, rng: np.random.Generator, wheel_radius_m: float) -> None:
        self.spec, self._rng = spec, rng
        self._wheel_noise_rad_s = spec.wheel_speed_white_std_m_s / wheel_radius_m
        self.ideal = spec == SensorSpec()
        self.latency_ticks = int(round(spec.pose_latency_s / period_s))
        self._hold_ticks = max(1, int(round(1.0 / (spec.pose_rate_hz * period_s))))
        self._keep = math.exp(-period_s / spec.pose_drift_time_s)
        self._kick = math.sqrt(1.0 - self._keep ** 2)
        normal = rng.standard_normal
        self.gyro_bias_rad_s = spec.gyro_bias_std_rad_s * float(normal())
        self.accel_bias_m_s2 = tuple(spec.accel_bias_std_m_s2 * float(v) for v in normal(3))
        self.wheel_radius_scale = 1.0 + spec.wheel_radius_scale_std * float(normal())
        self.steering_offset_rad = spec.steering_offset_std_rad * float(normal())
        drift = normal(3)
        self._drift = [spec.pose_drift_std_m * drift[0], spec.pose_drift_std_m * drift[1],
                       spec.heading_drift_std_rad * drift[2]]
        self._poses: deque[tuple[float, float, float]] = deque(maxlen=self.latency_ticks + 1)
        self._held: tuple[float, float, float] | None = None
        self._tick = 0

    def measure(self, x_m: float, y_m: float, yaw_rad: float, yaw_rate_rad_s: float,
                specific_force_m_s2: tuple[float, float, float],
                wheel_speed_rad_s: tuple[float, float, float, float]) -> Measurement:
        """This tick's measurement of the true pose, yaw rate, specific force and wheel speeds."""
        spec, normal = self.spec, self._rng.standard_normal
        if self.ideal:
            return Measurement(x_m, y_m, yaw_rad, True, 0, yaw_rate_rad_s, specific_force_m_s2,
                               wheel_speed_rad_s, 0.0)
        d, keep, kick = self._drift, self._keep, self._kick
        d[0] = keep * d[0] + kick * spec.pose_drift_std_m * normal()
        d[1] = keep * d[1] + kick * spec.pose_drift_std_m * normal()
        d[2] = keep * d[2] + kick * spec.heading_drift_std_rad * normal()
        white = normal(3)
        self._poses.append((x_m + d[0] + spec.pose_white_std_m * white[0],
                            y_m + d[1] + spec.pose_white_std_m * white[1],
                            yaw_rad + d[2] + spec.heading_white_std_rad * white[2]))
        fresh = self._tick % self._hold_ticks == 0 and len(self._poses) > self.latency_ticks
        if fresh or self._held is None:
            self._held = self._poses[0]
        self._tick += 1
        gyro = yaw_rate_rad_s + self.gyro_bias_rad_s + spec.gyro_white_std_rad_s * normal()
        acc = normal(3)
        force = tuple(f + b + spec.accel_white_std_m_s2 * n
                      for f, b, n in zip(specific_force_m_s2, self.accel_bias_m_s2, acc))
        wheel = normal(4)
        # a speed from these readings uses the radius the car assumes, off by the per-run scale
        speeds = tuple(w * self.wheel_radius_scale + self._wheel_noise_rad_s * n
                       for w, n in zip(wheel_speed_rad_s, wheel))
        x, y, yaw = self._held
        return Measurement(x, y, yaw, fresh, self.latency_ticks, gyro, force, speeds, self.steering_offset_rad)
