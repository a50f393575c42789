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
from collections.abc import Mapping
from typing import Any, Callable

import numpy as np

from simcar import __version__
from simcar.config import RunParams, SimConfig
from simcar.constants import GRAVITY_M_S2
from simcar.control.compensators import CommandCompensator
from simcar.control.drive_by_wire import DbwSteering, SpeedController, clamp
from simcar.control.mpc import MpcTracker
from simcar.control.tracker import OBSERVATION_COLUMNS, PreviewTracker, Tracker
from simcar.errors import SimcarError
from simcar.control.lateral_model import CarModel
from simcar.logs import EXTRA_COLUMNS, PREVIEW_TIME_S, REQUIRED_COLUMNS, TRUE_COLUMNS
from simcar.metrics import steering_oscillation, tracking_metrics
from simcar.plant.faults import fault_records
from simcar.plant.interface import Plant
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.steering_actuator import SteeringActuator, make_actuator, oscillation_floor_rad_s
from simcar.plant.tracks import Track
from simcar.plant.vehicle import steering_wheel_torque_nm
from simcar.sensing.estimator import StateEstimator
from simcar.sensing.sensors import Sensors, sensor_spec

COLUMNS: tuple[str, ...] = REQUIRED_COLUMNS + EXTRA_COLUMNS
MEASURED_COLUMNS: tuple[str, ...] = tuple(c for c in COLUMNS if c not in TRUE_COLUMNS)
"""The log row as `observe()` hands it to compensators, the Gymnasium env and plug-ins: no truth."""
STATUSES = ("completed", "off_road", "rolled_over", "stalled", "timeout")
FINISH_MARGIN_M = 1.0
"""A run completes once the car is this close to the track's end (along the path)."""
STALL_SPEED_M_S = 0.3
"""Below this speed (after STALL_GRACE_S from the start) the stall clock runs; `[run] stall_time_s` of it
ends the run as stalled."""
STALL_GRACE_S = 1.0
"""The first second of a run never counts towards a stall (the car may start slowly)."""
SENSOR_STREAM = 1
"""The sensors draw from their own generator, seeded (run seed, this): adding them changes no other draw."""


def wrap_rad(angle_rad: float) -> float:
    """`angle_rad` in [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def require_columns(who: str, needed: tuple[str, ...], available: tuple[str, ...], what: str) -> None:
    """SimcarError naming the columns `who` reads that `what` does not hold."""
    missing = [c for c in needed if c not in available]
    if missing:
        raise SimcarError(f"{who} reads {', '.join(missing)}, which {what} does not hold; "
                          "the columns are listed in simcar.logs (REQUIRED_COLUMNS, EXTRA_COLUMNS)")


def end_status(row: Mapping[str, float], roll_rad: float, pitch_rad: float, track_length_m: float, run: RunParams,
               slow_since_s: float | None) -> tuple[str | None, float | None]:
    """(how the run ends on this tick or None, when the car became slow or None), judged on the tick's log
    row (t, s, speed, lateral_error) and attitude; `slow_since_s` is the last tick's answer. Used by the
    closed loop, so the Gymnasium env's terminated / truncated follow it too (timeout is the loop's own)."""
    t, speed = row["t"], row["speed"]
    if row["s"] >= track_length_m - FINISH_MARGIN_M:
        return "completed", slow_since_s
    if abs(row["lateral_error"]) > run.max_lateral_error_m:
        return "off_road", slow_since_s
    if abs(roll_rad) > run.max_roll_pitch_rad or abs(pitch_rad) > run.max_roll_pitch_rad:
        return "rolled_over", slow_since_s
    if speed < STALL_SPEED_M_S and t > STALL_GRACE_S:
        slow_since_s = t if slow_since_s is None else slow_since_s
        return ("stalled" if t - slow_since_s > run.stall_time_s else None), slow_since_s
    return None, None


def default_tracker(track: Track, cfg: SimConfig, speed_override_m_s: float | None = None,
                    speed_scale: float = 1.0) -> Tracker:
    """The planning layer `[control] tracker` names: the preview tracker or the delay-aware MPC."""
    cls = MpcTracker if cfg.control.tracker == "mpc" else PreviewTracker
    return cls(track, cfg, speed_override_m_s, speed_scale)


@dataclass
class RunResult:
    """A finished run: its log columns, metadata and headline metrics."""

    columns: dict[str, np.ndarray]
    meta: dict[str, Any]
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        return self.meta["status"]


class Simulation:
    """One run, stepped a control tick at a time: `observe()` then `act(u)`, until `status` is set.

    `observe()` reads the sensors, projects onto the path, plans and returns this tick's log row
    with the nominal command (before compensation). `act(compensation_rad)` adds the compensation
    (clamped with the command to the steering range), records the row, judges the end conditions
    on this tick's state and, if the run goes on, steps the actuator and one control period of
    physics. Use as a context manager (it holds the plant). `simulate` is this loop.
    """

    def __init__(self, track: Track, cfg: SimConfig, *, speed_override_m_s: float | None = None,
                 speed_scale: float = 1.0, actuator_wrapper: Callable[[SteeringActuator], Any] | None = None,
                 plant_factory: Callable[[Track, SimConfig, float], Plant] | None = None,
                 tracker_factory: Callable[..., Any] | None = None,
                 sensor_wrapper: Callable[[Sensors], Any] | None = None) -> None:
        self.track, self.cfg = track, cfg
        self.period_s = period = cfg.control.control_period_s
        rng = np.random.default_rng(cfg.run.seed)
        v0 = cfg.run.initial_speed_m_s
        if v0 < 0:
            v0 = speed_override_m_s if speed_override_m_s is not None else speed_scale * track.speed_at(0.0)
        self.plant = (plant_factory or PyBulletPlant)(track, cfg, v0)
        try:
            actuator = make_actuator(cfg.actuator, period, rng)
            if actuator_wrapper is not None:
                actuator = actuator_wrapper(actuator)
            actuator.reset(0.0)
            self.actuator = actuator
            self.planner: Tracker = (tracker_factory or default_tracker)(track, cfg, speed_override_m_s, speed_scale)
            require_columns(f"tracker {self.planner.name}", self.planner.columns, OBSERVATION_COLUMNS, "the observation")
            self.dbw = DbwSteering(cfg.vehicle, cfg.control)
            self.speed_pi = SpeedController(cfg.control)
        except BaseException:
            self.plant.close()
            raise
        spec = sensor_spec(cfg.sensors.preset, cfg.sensors.noise_scale)
        self.sensors = Sensors(spec, period, np.random.default_rng([cfg.run.seed, SENSOR_STREAM]),
                               cfg.vehicle.wheel_radius_m)
        if sensor_wrapper is not None:
            self.sensors = sensor_wrapper(self.sensors)
        self.estimator: StateEstimator | None = None
        """The state estimator the controllers read (None with ideal sensors: they read the truth)."""
        if not self.sensors.ideal:
            self.estimator = StateEstimator(CarModel.from_config(cfg), spec, period, self.sensors.latency_ticks,
                                            cfg.sensors.estimate_side_force)
        self._s_hint_true = 0.0
        self.rows: list[dict[str, float]] = []
        self.status: str | None = None
        self._k = 0
        self._max_ticks = int(cfg.run.max_duration_s / period)
        self._s_hint = 0.0
        self._swa_meas, self._swa_true, self._prev_swa_true = 0.0, 0.0, 0.0
        self._state = self.plant.read_state()
        self._prev_world_v = self._state.world_velocity_com_m_s
        self._slow_since: float | None = None
        self._curvature = track.curvature_1_m.tolist()
        self._row: dict[str, float] | None = None
        self._last_cmd: float | None = None   # the steering-wheel command sent on the last tick
        self._eps = self.plant.eps   # the EPS column after the dead time, or None
        if self._max_ticks <= 0:
            self.status = "timeout"

    def __enter__(self) -> "Simulation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.plant.close()

    def observe(self) -> dict[str, float]:
        """This tick's log row (MEASURED_COLUMNS: without the plant's truth), with the nominal command and no
        compensation yet."""
        if self.status is not None:
            raise RuntimeError(f"the run has ended ({self.status})")
        track, cfg, period, state, k = self.track, self.cfg, self.period_s, self._state, self._k
        t = k * period
        x_true, y_true, z = state.position_m
        vx_true, vy_true, vz = state.velocity_m_s
        wx, wy, wz_true = state.angular_velocity_rad_s
        force = self.plant.specific_force_m_s2(state, self._prev_world_v, period) if k else (0.0, 0.0, GRAVITY_M_S2)
        s_true, lat_true, path_heading = track.project(x_true, y_true, self._s_hint_true)
        self._s_hint_true = s_true
        heading_true = wrap_rad(state.yaw_rad - path_heading)
        meas = self.sensors.measure(x_true, y_true, state.yaw_rad, wz_true, force, state.wheel_speed_rad_s)
        swa_meas, swa_true = self._swa_meas + meas.steering_offset_rad, self._swa_true
        if self.estimator is None:   # ideal sensors: the truth
            x, y, yaw, vx, vy, wz = x_true, y_true, state.yaw_rad, vx_true, vy_true, wz_true
            s, lat_err, heading_err = s_true, lat_true, heading_true
        else:
            rim = 0.5 * (meas.wheel_speed_rad_s[2] + meas.wheel_speed_rad_s[3]) * cfg.vehicle.wheel_radius_m
            est = self.estimator.update(meas, swa_meas, rim)
            x, y, yaw, vx, vy, wz = est.x_m, est.y_m, est.yaw_rad, est.vx_m_s, est.vy_m_s, est.yaw_rate_rad_s
            s, lat_err, path_heading = track.project(x, y, self._s_hint)
            self._s_hint = s
            heading_err = wrap_rad(yaw - path_heading)
        ax, ay, az = meas.specific_force_m_s2
        speed = math.hypot(vx, vy)
        if self._eps is not None:
            torque = self._eps.torque_nm
        else:
            torque = steering_wheel_torque_nm(cfg.vehicle, self._swa_meas / cfg.vehicle.steering_ratio, vx_true,
                                              vy_true, wz_true, (swa_true - self._prev_swa_true) / period)
        obs = {"t": t, "x": x, "y": y, "yaw": yaw, "vx": vx, "vy": vy, "wz": wz, "ax": ax, "ay": ay,
               "s": s, "lateral_error": lat_err, "heading_error": heading_err, "speed": speed,
               "steering_wheel_angle": swa_meas, "steering_wheel_torque": torque,
               "steering_wheel_angle_cmd_prev": swa_meas if self._last_cmd is None else self._last_cmd}
        plan = self.planner.command(obs)
        if plan.swa_cmd_rad is None:
            nominal = self.dbw.nominal_swa_rad(plan.yaw_rate_des_rad_s, plan.v_des_m_s, vx, wz)
        else:
            nominal = clamp(plan.swa_cmd_rad, cfg.vehicle.max_swa_rad)
        fl, fr, rl, rr = meas.wheel_speed_rad_s
        turning_radius = vx / wz if abs(wz) > 1e-3 else math.copysign(1e4, wz or 1.0)
        throttle, brake = self.speed_pi.step(plan.v_des_m_s, vx, period)
        s_preview = s + PREVIEW_TIME_S * max(vx, 0.0)
        kappa_preview = self._curvature[track.index_at(s_preview)] if s_preview < track.length_m else 0.0
        qx, qy, qz, qw = state.quaternion_xyzw
        steer_fl, steer_fr = state.steer_angle_rad
        spin_fl, spin_fr, spin_rl, spin_rr = state.wheel_angle_rad
        self._row = {
            "t": t, "x": x, "y": y, "z": z, "yaw": yaw, "qx": qx, "qy": qy, "qz": qz, "qw": qw,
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
            "true_x": x_true, "true_y": y_true, "true_yaw": state.yaw_rad, "true_vx": vx_true, "true_vy": vy_true,
            "true_wz": wz_true, "true_s": s_true, "true_lateral_error": lat_true, "true_heading_error": heading_true,
        }
        return {c: self._row[c] for c in MEASURED_COLUMNS}

    def act(self, compensation_rad: float | None = None, predicted_error_rad: float = math.nan,
            spread_rad: float = math.nan, authority: float = math.nan) -> str | None:
        """Send this tick's command (nominal + compensation; None: the nominal alone) and step; the end status
        or None. `spread_rad` (the ensemble members' spread) and `authority` (the compensator's scale, 0-1)
        are logged."""
        row, self._row = self._row, None
        if row is None:
            raise RuntimeError("act() needs observe() first")
        cfg, run, period, state = self.cfg, self.cfg.run, self.period_s, self._state
        nominal = row["steering_wheel_angle_cmd_nominal"]
        if compensation_rad is not None:
            cmd = clamp(nominal + compensation_rad, cfg.vehicle.max_swa_rad)
            row["steering_wheel_angle_cmd"] = cmd
            row["compensation"] = cmd - nominal
            row["predicted_error"] = predicted_error_rad
            row["predicted_error_spread"] = spread_rad
            row["compensation_authority"] = authority
        else:
            cmd = nominal
        self.rows.append(row)
        self._last_cmd = cmd
        truth = {"t": row["t"], "s": row["true_s"], "speed": math.hypot(row["true_vx"], row["true_vy"]),
                 "lateral_error": row["true_lateral_error"]}   # the run ends on what the car did
        self.status, self._slow_since = end_status(truth, state.roll_rad, state.pitch_rad, self.track.length_m, run,
                                                   self._slow_since)
        if self.status is not None:
            return self.status
        self._prev_swa_true = self._swa_true
        self._swa_true, self._swa_meas = self.actuator.step(cmd)
        plant = self.plant
        plant.apply_steering(self._swa_true, period)
        plant.apply_drive(row["throttle"], row["brake"], row["vx"])
        plant.step()
        if self._eps is not None:
            self._swa_true = self._eps.angle_rad
            self._swa_meas = self.actuator.measure(self._swa_true)
        self._prev_world_v = state.world_velocity_com_m_s
        self._state = plant.read_state()
        self._k += 1
        if self._k >= self._max_ticks:
            self.status = "timeout"
        return self.status


def simulate(track: Track, cfg: SimConfig, *, speed_override_m_s: float | None = None,
             speed_scale: float = 1.0, compensator: CommandCompensator | None = None, label: str = "baseline",
             extra_meta: dict[str, Any] | None = None,
             actuator_wrapper: Callable[[SteeringActuator], Any] | None = None,
             plant_factory: Callable[[Track, SimConfig, float], Plant] | None = None,
             on_tick: Callable[[dict[str, float]], None] | None = None,
             tracker_factory: Callable[..., Any] | None = None,
             sensor_wrapper: Callable[[Sensors], Any] | None = None) -> RunResult:
    """Drive `track` once with config `cfg`; returns the log and metrics. Deterministic in cfg.run.seed.

    `actuator_wrapper` (e.g. `simcar.plant.faults.actuator_wrapper`) wraps the actuator before the run;
    injected faults are listed in `meta["faults"]`. `plant_factory(track, cfg, start_speed_m_s)`
    builds the car (default: the PyBullet car, `PyBulletPlant`). `on_tick(row)` is called with each
    tick's finished log row, after its physics step (the live GUI draws and paces there).
    `tracker_factory(track, cfg, speed_override_m_s, speed_scale)` builds the planning layer
    (default: `default_tracker`, what `[control] tracker` names; a plug-in:
    `simcar.integrations.plugins.tracker_factory`). `sensor_wrapper` (e.g.
    `simcar.sensing.faults.sensor_wrapper`) wraps the sensors; its faults join `meta["faults"]`.
    """
    period = cfg.control.control_period_s
    with Simulation(track, cfg, speed_override_m_s=speed_override_m_s, speed_scale=speed_scale,
                    actuator_wrapper=actuator_wrapper, plant_factory=plant_factory,
                    tracker_factory=tracker_factory, sensor_wrapper=sensor_wrapper) as sim:
        if compensator is not None:
            require_columns(f"compensator {compensator.name}", compensator.columns, MEASURED_COLUMNS,
                            "the measured log row")
            compensator.reset()
        while sim.status is None:
            row = sim.observe()
            if compensator is not None:
                u, e_hat = compensator.compensate(row)
                sim.act(u, e_hat, compensator.last_spread_rad, compensator.authority)
            else:
                sim.act()
            if on_tick is not None:
                on_tick(sim.rows[-1])
    rows, status, actuator = sim.rows, sim.status, sim.actuator
    columns = _columns(rows)
    metrics = tracking_metrics(columns["true_lateral_error"], columns["steering_wheel_angle"], period)
    metrics["steering_oscillation_true"] = steering_oscillation(columns["steering_wheel_angle_true"], period)
    metrics["oscillation_floor"] = oscillation_floor_rad_s(cfg.actuator, period)
    if sim.estimator is not None:   # the estimate's RMS error against the truth, per state
        metrics["estimator_rms_error"] = {
            name: float(np.sqrt(np.mean((columns[name] - columns["true_" + name]) ** 2)))
            for name in ("x", "y", "vx", "vy", "wz", "lateral_error")}
        metrics["estimator_rejected_poses"] = sim.estimator.rejected_poses
    duration = float(columns["t"][-1]) if rows else 0.0
    metrics.update(duration=duration, status=status)
    faults = fault_records(actuator, compensator.predictor if compensator is not None else None)
    faults += [{"kind": type(f).__name__, "target": "sensors", **{k: v for k, v in vars(f).items()}, "count": n}
               for f, n in zip(getattr(sim.sensors, "faults", ()), getattr(sim.sensors, "counts", ()))]
    if faults:
        metrics["injected_faults"] = sum(f["count"] for f in faults)
    if compensator is not None:
        metrics["compensator_faults"] = int(compensator.faults)
    tracker_fault = None
    if sim.planner.faults is not None:   # a plug-in tracker behind its guard
        metrics["tracker_faults"] = int(sim.planner.faults)
        tracker_fault = sim.planner.fault_summary()
    meta = {
        "simcar_version": __version__, "track": track.name, "track_source": track.source,
        "track_fingerprint": track.fingerprint, "track_file_text": track.source_text, "seed": cfg.run.seed, "config": cfg.to_dict(),
        "control_period_s": period, "status": status, "label": label,
        "speed_override_m_s": speed_override_m_s, "speed_scale": speed_scale,
        "compensator": compensator.name if compensator is not None else None,
        "tracker": sim.planner.name, "tracker_fault": tracker_fault,
        "actuator_effective_delay_s": 0.0 if cfg.actuator.ideal else actuator.effective_delay_s,
        "actuator_rejected_commands": actuator.rejected_commands,
        "faults": faults, "metrics": metrics,
        "plant": draw.to_dict() if (draw := getattr(sim.plant, "draw", None)) is not None else None,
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
