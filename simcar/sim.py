"""The simulation loop: physics stepping, 20 Hz control ticks, logging.

Per control tick: read the sensors, project onto the path, plan (v_d, w_d),
compute the drive-by-wire nominal steering command, add the compensator's
output, send it to the delayed actuator, set the steering joints and the
drive/brake motors, then step the physics `physics_steps_per_tick` times with
no Python in between.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import numpy as np
import pybullet as p

from simcar import __version__
from simcar.plant.steering_actuator import SteeringActuator
from simcar.config import SimConfig
from simcar.control.drive_by_wire import DbwSteering, SpeedController, clamp
from simcar.control.tracker import PreviewTracker
from simcar.plant.faults import fault_records
from simcar.logs import EXTRA_COLUMNS, PREVIEW_TIME_S, REQUIRED_COLUMNS
from simcar.metrics import tracking_metrics
from simcar.plant.tracks import Track
from simcar.plant.vehicle import Vehicle, steering_wheel_torque_nm
from simcar.plant.road import build_world

COLUMNS: tuple[str, ...] = REQUIRED_COLUMNS + EXTRA_COLUMNS
_COL = {name: i for i, name in enumerate(COLUMNS)}
STATUSES = ("completed", "off_road", "rolled_over", "stalled", "timeout")


class CommandCompensator(Protocol):
    """What sits between the nominal command and the actuator."""

    name: str

    def reset(self) -> None: ...

    def compensate(self, row: dict[str, float]) -> tuple[float, float]:
        """(compensation_rad, predicted_error_rad) for this tick; row holds this tick's log values."""


@dataclass
class RunResult:
    """A finished run: its log columns, metadata and headline metrics."""

    columns: dict[str, np.ndarray]
    meta: dict[str, Any]
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        return self.meta["status"]


def open_world(track: Track, cfg: SimConfig, start_speed_m_s: float) -> tuple[int, Vehicle]:
    """A new DIRECT client with the track's ground and the car at the start, rolling at the given speed.

    The caller disconnects the client (`p.disconnect(client)`).
    """
    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        p.setTimeStep(1.0 / cfg.control.physics_hz, physicsClientId=client)
        p.setPhysicsEngineParameter(enableConeFriction=0, deterministicOverlappingPairs=1,
                                    physicsClientId=client)
        build_world(client, track, cfg.vehicle.tyre_friction, visual=False)
        start_pitch = math.atan(float(track.grade[0]))
        car = Vehicle(client, cfg.vehicle, track.xyz[0], float(track.heading_rad[0]), start_pitch, start_speed_m_s)
    except BaseException:
        p.disconnect(client)
        raise
    return client, car


def simulate(track: Track, cfg: SimConfig, *, speed_override_m_s: float | None = None,
             speed_scale: float = 1.0, compensator: CommandCompensator | None = None, label: str = "baseline",
             extra_meta: dict[str, Any] | None = None,
             actuator_wrapper: Callable[[SteeringActuator], Any] | None = None) -> RunResult:
    """Drive `track` once with config `cfg`; returns the log and metrics. Deterministic in cfg.run.seed.

    `actuator_wrapper` (e.g. `simcar.plant.faults.actuator_wrapper`) wraps the actuator before the run;
    injected faults are listed in `meta["faults"]`.
    """
    period = cfg.control.control_period_s
    n_sub = cfg.physics_steps_per_tick
    rng = np.random.default_rng(cfg.run.seed)
    v0 = cfg.run.initial_speed_m_s
    if v0 < 0:
        v0 = speed_override_m_s if speed_override_m_s is not None else speed_scale * track.speed_at(0.0)
    client, car = open_world(track, cfg, v0)
    try:
        actuator = SteeringActuator(cfg.actuator, period, rng)
        if actuator_wrapper is not None:
            actuator = actuator_wrapper(actuator)
        actuator.reset(0.0)
        planner = PreviewTracker(track, cfg.control, speed_override_m_s, speed_scale)
        dbw = DbwSteering(cfg.vehicle, cfg.control)
        speed_pi = SpeedController(cfg.control)
        if compensator is not None:
            compensator.reset()
        rows, status = _loop(track, cfg, car, actuator, planner, dbw, speed_pi, compensator, client, n_sub)
    finally:
        p.disconnect(client)
    data = np.array(rows, dtype=np.float64).reshape(-1, len(COLUMNS))
    columns = {name: data[:, i].copy() for i, name in enumerate(COLUMNS)}
    metrics = tracking_metrics(columns["lateral_error"], columns["steering_wheel_angle"], period)
    duration = float(columns["t"][-1]) if len(data) else 0.0
    metrics.update(duration=duration, status=status)
    faults = fault_records(actuator, getattr(compensator, "predictor", None))
    if faults:
        metrics["injected_faults"] = sum(f["count"] for f in faults)
    if getattr(compensator, "faults", None) is not None:
        metrics["compensator_faults"] = int(compensator.faults)
    meta = {
        "simcar_version": __version__, "track": track.name, "track_source": track.source,
        "track_fingerprint": track.fingerprint, "seed": cfg.run.seed, "config": cfg.to_dict(),
        "control_period_s": period, "status": status, "label": label,
        "speed_override_m_s": speed_override_m_s, "speed_scale": speed_scale,
        "compensator": compensator.name if compensator is not None else None,
        "actuator_effective_delay_s": 0.0 if cfg.actuator.ideal else actuator.effective_delay_s,
        "actuator_rejected_commands": actuator.rejected_commands,
        "faults": faults, "metrics": metrics,
    }
    if extra_meta:
        meta.update(extra_meta)
    return RunResult(columns, meta, metrics)


def _loop(track, cfg, car, actuator, planner, dbw, speed_pi, compensator, client, n_sub):
    period = cfg.control.control_period_s
    run = cfg.run
    rows: list[list[float]] = []
    s_hint = 0.0
    swa_meas, swa_true = 0.0, 0.0
    prev_swa_true = 0.0
    state = car.read_state()
    prev_world_v = state.world_velocity_com_m_s
    slow_since = None
    max_ticks = int(run.max_duration_s / period)
    status = "timeout"
    step = p.stepSimulation
    curvature = track.curvature_1_m.tolist()
    for k in range(max_ticks):
        t = k * period
        x, y, z = state.position_m
        vx, vy, vz = state.velocity_m_s
        wx, wy, wz = state.angular_velocity_rad_s
        ax, ay, az = car.specific_force_m_s2(state, prev_world_v, period) if k else (0.0, 0.0, 9.81)
        s, lat_err, path_heading = track.project(x, y, s_hint)
        s_hint = s
        heading_err = (state.yaw_rad - path_heading + math.pi) % (2 * math.pi) - math.pi
        speed = math.hypot(vx, vy)
        plan = planner.plan(s, lat_err, heading_err, vx)
        nominal = dbw.nominal_swa_rad(plan.yaw_rate_des_rad_s, plan.v_des_m_s, vx, wz)
        delta_meas = swa_meas / cfg.vehicle.steering_ratio
        torque = steering_wheel_torque_nm(cfg.vehicle, delta_meas, vx, vy, wz,
                                          (swa_true - prev_swa_true) / period)
        fl, fr, rl, rr = state.wheel_speed_rad_s
        turning_radius = vx / wz if abs(wz) > 1e-3 else math.copysign(1e4, wz or 1.0)
        throttle, brake = speed_pi.step(plan.v_des_m_s, vx, period)
        s_preview = s + PREVIEW_TIME_S * max(vx, 0.0)
        kappa_preview = curvature[track.index_at(s_preview)] if s_preview < track.length_m else 0.0
        row = [t, x, y, z, state.yaw_rad, *state.quaternion_xyzw, vx, vy, vz, wx, wy, wz, ax, ay, az,
               nominal, nominal, swa_meas, torque, fl, fr, rl, rr, turning_radius, plan.v_des_m_s,
               plan.yaw_rate_des_rad_s, throttle, brake, s, lat_err, heading_err, 0.0, math.nan,
               swa_true, *state.steer_angle_rad, *state.wheel_angle_rad, state.roll_rad, state.pitch_rad, speed,
               kappa_preview]
        if compensator is not None:
            u, e_hat = compensator.compensate(dict(zip(COLUMNS, row)))
            cmd = clamp(nominal + u, cfg.vehicle.max_swa_rad)
            row[_COL["steering_wheel_angle_cmd"]] = cmd
            row[_COL["compensation"]] = cmd - nominal
            row[_COL["predicted_error"]] = e_hat
        else:
            cmd = nominal
        rows.append(row)
        # end conditions, judged on this tick's state
        if s >= track.length_m - 1.0:
            status = "completed"
            break
        if abs(lat_err) > run.max_lateral_error_m:
            status = "off_road"
            break
        if abs(state.roll_rad) > run.max_roll_pitch_rad or abs(state.pitch_rad) > run.max_roll_pitch_rad:
            status = "rolled_over"
            break
        if speed < 0.3 and t > 1.0:
            slow_since = t if slow_since is None else slow_since
            if t - slow_since > run.stall_time_s:
                status = "stalled"
                break
        else:
            slow_since = None
        prev_swa_true = swa_true
        swa_true, swa_meas = actuator.step(cmd)
        car.apply_steering(swa_true, period)
        car.apply_drive(throttle, brake, vx)
        for _ in range(n_sub):
            step(physicsClientId=client)
        prev_world_v = state.world_velocity_com_m_s
        state = car.read_state()
    return rows, status
