"""The simulation loop: physics stepping, 20 Hz control ticks, logging.

Per control tick: read the sensors, project onto the path, plan (v_d, w_d),
compute the drive-by-wire nominal steering command, add the compensator's
output, send it to the delayed actuator, set the steering joints and the
drive/brake motors, then step the plant one control period (the PyBullet car:
`physics_steps_per_tick` physics steps with no Python in between).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from simcar import __version__
from simcar.config import SimConfig
from simcar.control.compensators import CommandCompensator
from simcar.control.drive_by_wire import DbwSteering, SpeedController, clamp
from simcar.control.tracker import PreviewTracker
from simcar.logs import EXTRA_COLUMNS, PREVIEW_TIME_S, REQUIRED_COLUMNS
from simcar.metrics import tracking_metrics
from simcar.plant.faults import fault_records
from simcar.plant.interface import Plant
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.steering_actuator import SteeringActuator
from simcar.plant.tracks import Track
from simcar.plant.vehicle import steering_wheel_torque_nm

COLUMNS: tuple[str, ...] = REQUIRED_COLUMNS + EXTRA_COLUMNS
STATUSES = ("completed", "off_road", "rolled_over", "stalled", "timeout")


@dataclass
class RunResult:
    """A finished run: its log columns, metadata and headline metrics."""

    columns: dict[str, np.ndarray]
    meta: dict[str, Any]
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        return self.meta["status"]


def simulate(track: Track, cfg: SimConfig, *, speed_override_m_s: float | None = None,
             speed_scale: float = 1.0, compensator: CommandCompensator | None = None, label: str = "baseline",
             extra_meta: dict[str, Any] | None = None,
             actuator_wrapper: Callable[[SteeringActuator], Any] | None = None,
             plant_factory: Callable[[Track, SimConfig, float], Plant] | None = None) -> RunResult:
    """Drive `track` once with config `cfg`; returns the log and metrics. Deterministic in cfg.run.seed.

    `actuator_wrapper` (e.g. `simcar.plant.faults.actuator_wrapper`) wraps the actuator before the run;
    injected faults are listed in `meta["faults"]`. `plant_factory(track, cfg, start_speed_m_s)`
    builds the car (default: the PyBullet car, `PyBulletPlant`).
    """
    period = cfg.control.control_period_s
    rng = np.random.default_rng(cfg.run.seed)
    v0 = cfg.run.initial_speed_m_s
    if v0 < 0:
        v0 = speed_override_m_s if speed_override_m_s is not None else speed_scale * track.speed_at(0.0)
    make_plant = plant_factory or PyBulletPlant
    with make_plant(track, cfg, v0) as plant:
        actuator = SteeringActuator(cfg.actuator, period, rng)
        if actuator_wrapper is not None:
            actuator = actuator_wrapper(actuator)
        actuator.reset(0.0)
        planner = PreviewTracker(track, cfg.control, speed_override_m_s, speed_scale)
        dbw = DbwSteering(cfg.vehicle, cfg.control)
        speed_pi = SpeedController(cfg.control)
        if compensator is not None:
            compensator.reset()
        rows, status = _loop(track, cfg, plant, actuator, planner, dbw, speed_pi, compensator)
    columns = _columns(rows)
    metrics = tracking_metrics(columns["lateral_error"], columns["steering_wheel_angle"], period)
    duration = float(columns["t"][-1]) if rows else 0.0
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


def _columns(rows: list[dict[str, float]]) -> dict[str, np.ndarray]:
    """The log's columns (float64) from the per-tick rows, each built by column name."""
    if rows and rows[0].keys() != set(COLUMNS):
        missing, extra = set(COLUMNS) - rows[0].keys(), rows[0].keys() - set(COLUMNS)
        raise RuntimeError(f"log row does not match COLUMNS: missing {sorted(missing)}, extra {sorted(extra)}")
    return {name: np.array([row[name] for row in rows], dtype=np.float64) for name in COLUMNS}


def _loop(track, cfg, plant, actuator, planner, dbw, speed_pi, compensator):
    period = cfg.control.control_period_s
    run = cfg.run
    rows: list[dict[str, float]] = []
    s_hint = 0.0
    swa_meas, swa_true = 0.0, 0.0
    prev_swa_true = 0.0
    state = plant.read_state()
    prev_world_v = state.world_velocity_com_m_s
    slow_since = None
    max_ticks = int(run.max_duration_s / period)
    status = "timeout"
    curvature = track.curvature_1_m.tolist()
    for k in range(max_ticks):
        t = k * period
        x, y, z = state.position_m
        vx, vy, vz = state.velocity_m_s
        wx, wy, wz = state.angular_velocity_rad_s
        ax, ay, az = plant.specific_force_m_s2(state, prev_world_v, period) if k else (0.0, 0.0, 9.81)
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
        qx, qy, qz, qw = state.quaternion_xyzw
        steer_fl, steer_fr = state.steer_angle_rad
        spin_fl, spin_fr, spin_rl, spin_rr = state.wheel_angle_rad
        row = {
            "t": t, "x": x, "y": y, "z": z, "yaw": state.yaw_rad, "qx": qx, "qy": qy, "qz": qz, "qw": qw,
            "vx": vx, "vy": vy, "vz": vz, "wx": wx, "wy": wy, "wz": wz, "ax": ax, "ay": ay, "az": az,
            "steering_wheel_angle_cmd_nominal": nominal, "steering_wheel_angle_cmd": nominal,
            "steering_wheel_angle": swa_meas, "steering_wheel_torque": torque,
            "wheel_speed_fl": fl, "wheel_speed_fr": fr, "wheel_speed_rl": rl, "wheel_speed_rr": rr,
            "turning_radius": turning_radius, "v_des": plan.v_des_m_s, "yaw_rate_des": plan.yaw_rate_des_rad_s,
            "throttle": throttle, "brake": brake, "s": s, "lateral_error": lat_err, "heading_error": heading_err,
            "compensation": 0.0, "predicted_error": math.nan, "steering_wheel_angle_true": swa_true,
            "steer_angle_fl": steer_fl, "steer_angle_fr": steer_fr, "wheel_angle_fl": spin_fl,
            "wheel_angle_fr": spin_fr, "wheel_angle_rl": spin_rl, "wheel_angle_rr": spin_rr,
            "roll": state.roll_rad, "pitch": state.pitch_rad, "speed": speed, "path_curvature_preview": kappa_preview,
            "predicted_error_spread": math.nan, "compensation_authority": math.nan,
        }
        if compensator is not None:
            u, e_hat = compensator.compensate(dict(row))
            cmd = clamp(nominal + u, cfg.vehicle.max_swa_rad)
            row["steering_wheel_angle_cmd"] = cmd
            row["compensation"] = cmd - nominal
            row["predicted_error"] = e_hat
            row["predicted_error_spread"] = getattr(compensator, "last_spread_rad", math.nan)
            row["compensation_authority"] = getattr(compensator, "authority", math.nan)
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
        plant.apply_steering(swa_true, period)
        plant.apply_drive(throttle, brake, vx)
        plant.step()
        prev_world_v = state.world_velocity_com_m_s
        state = plant.read_state()
    return rows, status
