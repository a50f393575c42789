"""Every tunable number of a run, as frozen dataclasses, loaded from TOML.

A config file has one table per dataclass (`[vehicle]`, `[actuator]`,
`[control]`, `[compensator]`, `[run]`); any key left out keeps its default.
Units are SI and radians; names carry the unit. `swa` is the steering-wheel
angle, `delta` the road-wheel angle, `swa = steering_ratio * delta`.
"""
from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simcar.errors import SimcarError

TYRE_MODELS = ("fiala", "contact")
SUSPENSIONS = ("rigid", "raycast")
TYRE_LOADS = ("strut", "static")
TRACKERS = ("preview", "mpc")
ACTUATOR_MODELS = ("eps", "dead_time")
SENSOR_PRESETS = ("ideal", "rtk_ins", "gnss_mems")


@dataclass(frozen=True)
class VehicleParams:
    """The MKZ-like car (Dataspeed dbw_mkz constants)."""

    wheelbase_m: float = 2.85
    track_m: float = 1.58
    wheel_radius_m: float = 0.33
    mass_kg: float = 1736.0
    steering_ratio: float = 14.8
    max_swa_rad: float = 8.2
    max_drive_torque_nm: float = 1800.0
    """Total front-axle drive torque at full throttle (~3 m/s^2 on the flat)."""
    max_brake_torque_nm: float = 6000.0
    """Total brake torque over the four wheels at full brake (~1 g)."""
    tyre_friction: float = 1.0
    """Coulomb friction coefficient, tyre on road (dry asphalt ~1.0); also the tyre model's mu."""
    steer_joint_force_nm: float = 4000.0
    """Torque the steering joints' position motors may use to follow the steering."""
    tyre_model: str = "fiala"
    """"fiala" (default): lateral tyre forces from slip (simcar.plant.tyres), the contact carries only
    the longitudinal force; "contact": PyBullet's Coulomb contact does it all (a no-slip car:
    understeer ~0 deg/g; examples/first_landing_plant.toml)."""
    cornering_stiffness_front_n_rad: float = 1.2e5
    """Front axle cornering stiffness (both tyres). Mid-size sedan values are 1e5-1.6e5 N/rad per
    axle (Rajamani, Vehicle Dynamics and Control, 2nd ed., ch. 2-3); Apollo's MKZ lateral
    controller uses 155 495 N/rad on each axle (modules/control/conf/control_conf.pb.txt, cf/cr)."""
    cornering_stiffness_rear_n_rad: float = 1.4e5
    """Rear axle cornering stiffness (both tyres); above the front's, as on a front-heavy FWD sedan,
    for a mildly understeering car (~1.6 deg/g with the URDF's axle loads)."""
    relaxation_length_m: float = 0.4
    """Tyre lateral relaxation length: travel over which a slip builds its force (passenger-car
    tyres ~0.3-0.6 m; Pacejka, Tire and Vehicle Dynamics, 3rd ed., sec. 7.2)."""
    # aligning moment and the power steering
    trail_m: float = 0.045
    """Pneumatic plus mechanical trail: aligning moment arm of the front lateral force
    (passenger cars ~0.03-0.05 m; Gillespie, Fundamentals of Vehicle Dynamics, ch. 8)."""
    power_assist_ratio: float = 0.8
    """Share of the column load the electric power steering's motor carries: the EPS turns a
    torque demand T into T / (1 - ratio) on the column."""
    column_damping_nms_rad: float = 0.35
    """Viscous damping of the steering column in the `[actuator] model = "dead_time"` torque signal."""
    # the running gear (simcar.plant.suspension)
    suspension: str = "raycast"
    """"rigid": the sphere wheels roll on the road and PyBullet's contacts carry the loads (kept as a
    preset beside the raycast car); "raycast": one ray per wheel finds the road and a spring-damper
    strut carries the corner, the wheels only show (simcar.plant.suspension); needs the "fiala" tyres."""
    ride_frequency_front_hz: float = 1.3
    """Raycast car: the front corners' natural frequency on their springs (passenger cars ~1.0-1.5 Hz,
    front below rear for a flat ride; Gillespie, Fundamentals of Vehicle Dynamics, ch. 5)."""
    ride_frequency_rear_hz: float = 1.45
    """Raycast car: the rear corners' natural frequency on their springs."""
    suspension_damping_ratio: float = 0.35
    """Raycast car: the struts' damping as a share of critical (passenger cars 0.2-0.4; Gillespie, ch. 5)."""
    bump_travel_m: float = 0.08
    """Raycast car: strut compression from the static height to the bump stop (m)."""
    anti_roll_front_n_m: float = 14000.0
    """Raycast car: front anti-roll bar as a wheel rate on the left-right compression difference (N/m),
    sized for a roll gradient of about 4 deg/g (passenger cars ~3-7 deg/g; Gillespie, ch. 8)."""
    anti_roll_rear_n_m: float = 5000.0
    """Raycast car: rear anti-roll bar, as the front's (the front carries about 60 % of the roll
    stiffness, as on a front-heavy sedan)."""
    cornering_stiffness_peak_load_ratio: float = 2.0
    """Raycast car: the tyre's cornering stiffness follows Pacejka's K(Fz) = c1 sin(2 atan(Fz / c2)),
    c2 this many times the static load (Magic Formula's p_Ky2, about 1.5-2.5 for passenger-car
    tyres; Pacejka, Tire and Vehicle Dynamics, 3rd ed., sec. 4.3.2), c1 giving the stated cornering
    stiffness at the static load."""
    pneumatic_trail_m: float = 0.03
    """Raycast car: the part of trail_m that is the tyre's pneumatic trail; it shrinks to 0 at full
    sliding (Fiala's brush model, Pacejka sec. 3.2.3) and changes side in reverse; the rest of
    trail_m is the mechanical (caster) trail."""
    tyre_loads: str = "strut"
    """Raycast car: the tyres' normal loads, "strut" (the struts' forces: load transfer acts) or
    "static" (fixed at the static corner loads: the check of what load transfer does)."""


@dataclass(frozen=True)
class ActuatorParams:
    """The delayed steering actuator: steering-wheel angle command in, angle out.

    A dead time, then (model "eps") the EPS column against the tyres' aligning moment, or
    (model "dead_time") a rate limit, a first-order lag, backlash; an angle limit; a coloured
    (Ornstein-Uhlenbeck) disturbance and white measurement noise. `ideal = true`
    (`--no-delay`) removes all of it. Defaults are calibrated so that `simcar analyze` on
    the default collection finds the paper's figures (tau_hat 0.22 s, 71.3 % of the error
    due to the delay, the rest ~90 % deterministic EPS behaviour, ~10 % random).
    """

    model: str = "eps"
    """"eps" (default): after the dead time, an electric power steering (simcar.plant.eps) moves the
    column against the front tyres' aligning moment (needs `[vehicle] tyre_model = "fiala"`); lag and
    backlash are then unused, the rate limit caps the column speed. "dead_time": a transport
    delay -> rate limit -> lag -> backlash, no load (with dead_time_s = 0.2 and `[vehicle] tyre_model =
    "contact"`: examples/first_landing_plant.toml)."""
    dead_time_s: float = 0.15
    """Pure transport delay before the actuator (s; 3 control ticks, 12 FIFO substeps). With the EPS's
    lag and compliance it is what `simcar analyze` measures as the paper's delay (tau_hat 0.2 s);
    the "dead_time" model needs 0.2 s for the same tau_hat."""
    lag_tau_s: float = 0.0
    rate_limit_rad_s: float = 7.0
    """Steering-wheel rate limit (the "eps" model: the assist motor's top column speed); Apollo's
    MKZ vehicle_param gives max_steer_angle_rate 6.98 rad/s (400 deg/s)."""
    max_swa_rad: float = 8.2
    backlash_rad: float = 0.0
    disturbance_std_rad: float = 0.04
    """Std of the "dead_time" model's OU disturbance on its output angle."""
    disturbance_corr_time_s: float = 0.5
    measurement_noise_std_rad: float = 0.004
    substeps: int = 4
    """Steps per control period of the dead-time FIFO (and the "dead_time" lag and rate limit); with the
    EPS it must divide the physics steps per control period (4 at 80 Hz)."""
    ideal: bool = False
    eps_disturbance_std_rad: float = 0.01
    """Std of the "eps" model's OU disturbance, added to the EPS's reference (the random part
    of the error; the EPS's own tracking error is the deterministic part)."""
    eps_column_inertia_kg_m2: float = 0.06
    """Column inertia at the steering wheel: wheel ~0.03-0.04 kg m^2 plus the assist motor's rotor
    through its worm gear."""
    eps_damping_nms_rad: float = 2.0
    """Column damping at the steering wheel, mostly the motor's back-EMF through the gear (with
    kp and the inertia: a damping ratio of ~0.4; the lag it adds is about b (1 - assist) / kp)."""
    eps_coulomb_friction_nm: float = 2.0
    """Column and rack Coulomb friction at the steering wheel (~1-2 N m in column EPS systems)."""
    eps_max_torque_nm: float = 8.0
    """Limit of the position loop's torque demand (Dataspeed dbw_mkz SteeringCmd torque range
    +-8 N m); the column gets it divided by (1 - power_assist_ratio)."""
    eps_kp_nm_rad: float = 20.0
    """Position loop: torque demand per rad of steering-wheel angle error; with the assist, the column
    stiffness kp / (1 - assist) = 100 N m/rad against the aligning moment (~0.09 rad of steering-wheel
    deflection at 3000 N of front lateral force)."""
    eps_ki_nm_rad_s: float = 0.0
    """Position loop: torque demand per rad s of integrated error (held while saturated)."""
    eps_kd_nms_rad: float = 0.0
    """Position loop: torque demand per rad/s of column rate (on the measured rate)."""


@dataclass(frozen=True)
class ControlParams:
    """Planning layer (the preview tracker, simcar/control/tracker.py) and drive-by-wire layer at 20 Hz."""

    control_period_s: float = 0.05
    physics_hz: float = 80.0
    """Rate of the plant's own per-step work (s^-1): tyre forces, struts, the EPS column. A control
    period must be a whole number of these steps."""
    solver_substeps: int = 6
    """Bullet's integration steps per physics step (the tyre and strut forces held over them): the body's
    motion is integrated at physics_hz x solver_substeps (480 Hz). The pair is the convergence study's
    choice (tools/convergence_study.py, docs/convergence.md): every DLC headline figure within 1 % of
    960 Hz, at the lowest cost."""
    lookahead_min_m: float = 3.0
    lookahead_time_s: float = 1.0
    """Feedback preview distance Ld = max(lookahead_min_m, lookahead_time_s * v)."""
    curvature_preview_s: float = 0.2
    """The path curvature fed forward is read this far ahead (0: at the car's own position).
    The three tracker defaults are the tracker rule's choice on the ideal actuator among the settings
    with which the delayed car completes every tuning run up to 0.3 s dead time
    (simcar/experiments/tuning.py, run by tools/tune_tracker.py on the RFS training roads), frozen."""
    yaw_rate_feedback_gain: float = 0.0
    """Dataspeed YawControl's optional feedback on measured yaw rate (rad of swa per rad/s)."""
    speed_kp: float = 0.35
    """Throttle (or brake) fraction per m/s of speed error."""
    speed_ki: float = 0.08
    """Throttle fraction per m of integrated speed error."""
    max_planned_lateral_accel_m_s2: float = 5.0
    """A speed profile scaled up (collect, sweep) is lowered in curves to stay below this."""
    speed_preview_s: float = 1.0
    """The speed target is read this far ahead along the path."""
    min_speed_for_yaw_m_s: float = 0.5
    tracker: str = "preview"
    """The planning layer: "preview" (the preview tracker, a yaw-rate command through drive-by-wire) or
    "mpc" (simcar.control.mpc: a steering-wheel command from a delay-aware MPC, `[mpc]`)."""
    understeer_feedforward: bool = True
    """The preview tracker's curvature feedforward includes the understeer term: it asks for the curvature
    kappa (1 + K_us v^2 / L), so that the kinematic drive-by-wire steers L kappa + K_us v^2 kappa (K_us from
    `[vehicle]` and `[mpc] cg_to_rear_axle_m`); false: the kinematic feedforward alone (the Dataspeed stack's).
    On the ideal actuator it takes the DLC's max error from 0.139 to 0.084 m at the same oscillation."""


@dataclass(frozen=True)
class MpcParams:
    """The delay-aware MPC tracker (`[control] tracker = "mpc"`): a linear MPC on the dynamic-bicycle
    path-error model (simcar.control.lateral_model) behind the actuator model it is told."""

    horizon_ticks: int = 25
    """Prediction horizon after the dead time, in control ticks (25: 1.25 s)."""
    q_lateral: float = 1.0
    """Weight of the squared lateral error (per m^2), each predicted tick."""
    q_heading: float = 0.3
    """Weight of the squared heading error (per rad^2), each predicted tick."""
    r_rate: float = 0.003
    """Weight of the squared change of the steering-wheel command per tick (per rad^2)."""
    r_reference: float = 0.0001
    """Weight of the squared distance of the command from the steady-state steering for the path's
    curvature (per rad^2 of steering-wheel angle). The three weights are the tracker rule's choice over
    simcar.experiments.tuning.MPC_GRID on the training roads with the identified actuator at the default
    dead time (tools/tune_mpc.py on the raycast car, score 1.864; on the ideal actuator it chose
    q_heading 3.0, r_rate 0.003, r_reference 0.0001, which `simcar compare`'s no-delay MPC row uses),
    then frozen."""
    cg_to_rear_axle_m: float = 1.62
    """The model's centre of mass ahead of the rear axle (the URDF body's 1.62 m)."""
    model_mass_kg: float = 1736.0
    """The mass the controllers' model of the car assumes (the spec sheet's curb weight with a driver;
    the plant's own mass is its URDF's)."""
    model_cornering_stiffness_front_n_rad: float = 93800.0
    model_cornering_stiffness_rear_n_rad: float = 103700.0
    """The axle cornering stiffnesses the controllers are told (the MPC, the model-based compensator,
    the preview tracker's understeer feedforward, the state estimator): `simcar identify data/collect`'s
    fit on the default collection's training runs (R^2 0.95 lateral force, 0.80 yaw moment; an
    understeer gradient of 1.84 deg/g, the skidpad measures 1.87), never `[vehicle]`'s, which are the
    plant's and which a real car does not tell. `simcar identify` prints the lines for another plant."""
    yaw_inertia_kg_m2: float = 3000.0
    """The model's yaw moment of inertia (the URDF's body 2773 kg m^2 plus the wheels and knuckles)."""
    actuator_dead_time_s: float = 0.1
    """The actuator model the MPC is told: dead time (rounded to whole control ticks)."""
    actuator_lag_tau_s: float = 0.107833
    """... first-order lag time constant (s)."""
    actuator_gain: float = 0.978804
    """... static gain (measured angle per commanded angle). The three defaults are `simcar identify
    data/collect`'s fit on the default collection's training runs (1.75 ticks of dead time, rounded to 2,
    a 0.108 s lag and a gain of 0.979: RMSE 0.0197 rad against 0.0317 for the best pure delay, 3 ticks);
    the EPS's compliance and lag trade against part of the 0.15 s dead time. On the ideal actuator the
    MPC is told the ideal model."""
    actuator_residual_model: str = ""
    """A model folder from `simcar train LOGS --residual-of actuator.json`: the learned error of the
    identified actuator model at the end of the pipeline, subtracted from the MPC's rolled-forward
    road-wheel angle each tick ("": none)."""
    actuator_residual_gain: float = 1.0
    """How much of the learned residual is taken off (0: none, 1: all). `simcar compare` uses the gain
    rule's choice from {0, 0.25, 0.5, 0.75, 1} on the training roads (tools/tune_mpc.py), so that a
    residual that does harm there is switched off."""
    residual_spread_full_factor: float = 1.0
    residual_spread_zero_factor: float = 3.0
    """The residual's online guard (simcar.control.authority): full authority while its members' spread
    stays below full_factor times the 99th percentile of their spread on the validation runs (stored
    with the model), none from zero_factor times it, linear between; 0 for zero_factor turns it off.
    Where the residual is asked about what it was not trained on, its members disagree and the MPC falls
    back to the identified model."""
    residual_accuracy_time_constant_s: float = 4.0
    residual_accuracy_margin: float = 0.3
    """The residual's accuracy guard: each prediction is scored on the steering-wheel angle measured a
    dead time later, the squared errors of the identified model alone and with the residual averaged
    over this time constant (s; 0 turns the guard off); full authority while the residual cuts that
    error by at least `margin` (a share), none where it does not cut it. (The first choice, 2 s and
    0.1, let an unreliable residual flicker in and out on crest_road and raise the MPC's oscillation
    by 15 %; these values and the 1 s lag below were set after that, so crest_road no longer tests
    them blind: docs/design.md, Pitfalls.)"""
    residual_authority_time_constant_s: float = 1.0
    """The guards' factor follows its target through a first-order lag of this time constant (s)."""


@dataclass(frozen=True)
class CompensatorParams:
    """Eq. (5) of the paper: PI on straight road, PD in curves, on the predicted error."""

    kp: float = 0.5
    ki: float = 0.0
    kd: float = 0.05
    """kp, ki, kd chosen by tools/tune_compensator.py (the gain rule of simcar/experiments/tuning.py
    on the RFS training roads, default plant and model), then frozen: score 1.755 (2.0 = no change);
    the grid is flat there (kp 0.5 with ki 0 scores 1.756 at kd 0.02 and 1.758 at kd 0, with ki 0.5
    1.759-1.760), so the integral and derivative terms buy next to nothing on this plant."""
    yaw_rate_threshold_rad_s: float = math.radians(2.0)
    max_compensation_rad: float = 1.5
    """Authority: |compensation| at the steering wheel never exceeds this."""
    max_compensation_rate_rad_s: float = 10.0
    """Authority: the compensation changes by at most this per second."""
    max_abs_prediction_rad: float = 3.0
    """Predictions beyond this (or NaN/inf) are rejected and count as faults."""
    transfer_time_constant_s: float = 0.25
    """Bumpless PI/PD switch: the output difference at a switch decays with this time constant."""
    max_prediction_residual_rad: float = 0.5
    """Prediction monitor: the compensation is zero while the smoothed RMS residual of the
    predictions against what happened (`LearnedCompensator`) exceeds this."""
    residual_time_constant_s: float = 0.5
    """Smoothing time constant of the prediction monitor's residual."""
    spread_full_authority_rad: float = 0.03
    spread_zero_authority_rad: float = 0.0
    """Authority by ensemble disagreement: full while the members' spread (std) of the prediction is
    below the first, none above the second, linear between; spread_zero_authority_rad = 0 turns it off."""
    range_margin_std: float = 0.0
    """Authority by input range: none once a feature lies this many training standard deviations
    outside its training range, linear from full at the range's edge; 0 turns it off."""
    prediction_filter_time_constant_s: float = 0.1
    """First-order low-pass on the predicted error before the eq. (5) stage (0: none)."""
    prediction_deadband_rad: float = 0.04
    """The (filtered) prediction shrinks towards zero by this much before the stage (soft deadband,
    0: none): errors the size of the unpredictable actuator noise get no compensation."""
    authority_time_constant_s: float = 0.25
    """The authority factor follows its target through a first-order lag of this time constant."""


@dataclass(frozen=True)
class SensorParams:
    """What the controllers see of the car (simcar.sensing): the sensor set and the state estimator."""

    preset: str = "ideal"
    """"ideal": the plant's exact state, no latency (the oracle); "rtk_ins": RTK GNSS/INS pose, MEMS IMU,
    wheel speeds and steering sensor, through the state estimator; "gnss_mems": a cheaper GNSS
    receiver and automotive IMU (simcar.sensing.sensors.PRESETS gives each figure and its source)."""
    noise_scale: float = 1.0
    """Every noise, bias and drift std of the preset times this (0: exact values with the preset's
    rate and latency)."""


@dataclass(frozen=True)
class RunParams:
    """Run-level settings: start, limits that end a run early, seed."""

    seed: int = 0
    initial_speed_m_s: float = -1.0
    """Speed at the start; negative means the track's speed at s = 0."""
    max_lateral_error_m: float = 3.0
    """A run whose |lateral error| exceeds this has left the road and stops."""
    max_roll_pitch_rad: float = 0.8
    """A run whose roll or pitch exceeds this has rolled over and stops."""
    max_duration_s: float = 300.0
    stall_time_s: float = 10.0
    """A run that stays below 0.3 m/s this long (after the start) has stalled."""


@dataclass(frozen=True)
class SimConfig:
    """Everything a run depends on, besides the track."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    control: ControlParams = field(default_factory=ControlParams)
    compensator: CompensatorParams = field(default_factory=CompensatorParams)
    run: RunParams = field(default_factory=RunParams)
    mpc: MpcParams = field(default_factory=MpcParams)
    sensors: SensorParams = field(default_factory=SensorParams)

    @property
    def physics_steps_per_tick(self) -> int:
        return physics_steps_per_tick(self.control.control_period_s, self.control.physics_hz)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return dataclasses.asdict(self)

    def replace(self, section: str, **values: Any) -> "SimConfig":
        """A copy with some keys of one section changed (validated)."""
        new = dataclasses.replace(self, **{section: dataclasses.replace(getattr(self, section), **values)})
        validate(new)
        return new


def physics_steps_per_tick(control_period_s: float, physics_hz: float) -> int:
    """Physics steps per control period; the period must be a whole number of steps."""
    n = control_period_s * physics_hz
    if control_period_s <= 0 or physics_hz <= 0 or abs(n - round(n)) > 1e-6 or round(n) < 1:
        raise SimcarError(
            f"control period {control_period_s} s is not a whole number of physics steps at "
            f"{physics_hz} Hz; choose control.physics_hz so that period * hz is an integer (e.g. 80)")
    return int(round(n))


_CLASSES = {"vehicle": VehicleParams, "actuator": ActuatorParams, "control": ControlParams,
            "compensator": CompensatorParams, "run": RunParams, "mpc": MpcParams, "sensors": SensorParams}


def _coerce(section: str, key: str, value: Any, default: Any) -> Any:
    where = f"[{section}] {key}"
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise SimcarError(f"config {where} must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise SimcarError(f"config {where} must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SimcarError(f"config {where} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise SimcarError(f"config {where} must be finite, got {value!r}")
        return float(value)
    if isinstance(default, str) and not isinstance(value, str):
        raise SimcarError(f"config {where} must be a string, got {value!r}")
    return value


def from_dict(data: dict[str, Any], base: SimConfig | None = None) -> SimConfig:
    """A config from nested tables; unknown sections or keys are errors."""
    cfg = base or SimConfig()
    for section, values in data.items():
        if section not in _CLASSES:
            raise SimcarError(f"config has unknown table [{section}]; known tables: {', '.join(_CLASSES)}")
        if not isinstance(values, dict):
            raise SimcarError(f"config [{section}] must be a table of key = value lines")
        current = getattr(cfg, section)
        known = {f.name for f in dataclasses.fields(current)}
        changes = {}
        for key, value in values.items():
            if key not in known:
                raise SimcarError(f"config [{section}] has unknown key {key!r}; known keys: {', '.join(sorted(known))}")
            changes[key] = _coerce(section, key, value, getattr(current, key))
        cfg = dataclasses.replace(cfg, **{section: dataclasses.replace(current, **changes)})
    validate(cfg)
    return cfg


def read_toml(path: str | Path, what: str = "config") -> dict[str, Any]:
    """The tables of the TOML file at `path`; a missing, unreadable or malformed file is a one-line
    SimcarError naming it as `what` ("config", "grid", ...)."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SimcarError(f"{what} file {path} does not exist; pass an existing .toml file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SimcarError(f"{what} file {path} is not valid TOML ({exc}); fix the syntax") from None
    except IsADirectoryError:
        raise SimcarError(f"{what} path {path} is a directory; pass a .toml file") from None


def load_config(path: str | Path | None) -> SimConfig:
    """The defaults, overridden by the TOML file at `path` (if given)."""
    if path is None:
        return SimConfig()
    return from_dict(read_toml(path, "config"))


def toml_value(value: Any) -> str:
    """`value` as TOML text that reads back equal: floats by their shortest repr, strings quoted."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)   # shortest text that reads back as the same float
    if isinstance(value, str):
        return json.dumps(value)   # a TOML basic string
    return str(value)


def to_toml(cfg: SimConfig) -> str:
    """The whole config as TOML (one table per section, every key); `load_config` reads it back equal."""
    lines = []
    for section, cls in _CLASSES.items():
        lines += [f"[{section}]", *(f"{f.name} = {toml_value(getattr(getattr(cfg, section), f.name))}"
                                    for f in dataclasses.fields(cls)), ""]
    return "\n".join(lines)


def validate(cfg: SimConfig) -> None:
    """Raise SimcarError for impossible parameter values."""
    def positive(section: str, key: str, allow_zero: bool = False) -> None:
        value = getattr(getattr(cfg, section), key)
        if value < 0 or (value == 0 and not allow_zero):
            rel = ">= 0" if allow_zero else "> 0"
            raise SimcarError(f"config [{section}] {key} = {value} is impossible; it must be {rel}")

    def choice(section: str, key: str, choices: tuple[str, ...]) -> None:
        value = getattr(getattr(cfg, section), key)
        if value not in choices:
            raise SimcarError(f"config [{section}] {key} = {value!r} is unknown; choose one of {', '.join(choices)}")

    for key in ("wheelbase_m", "track_m", "wheel_radius_m", "mass_kg", "steering_ratio", "max_swa_rad",
                "max_drive_torque_nm", "max_brake_torque_nm", "tyre_friction", "steer_joint_force_nm",
                "cornering_stiffness_front_n_rad", "cornering_stiffness_rear_n_rad", "relaxation_length_m", "trail_m"):
        positive("vehicle", key)
    if not 0.0 <= cfg.vehicle.power_assist_ratio < 1.0:
        raise SimcarError(f"config [vehicle] power_assist_ratio = {cfg.vehicle.power_assist_ratio} must be in [0, 1)")
    for key in ("dead_time_s", "lag_tau_s", "backlash_rad", "disturbance_std_rad", "measurement_noise_std_rad",
                "eps_disturbance_std_rad"):
        positive("actuator", key, allow_zero=True)
    for key in ("rate_limit_rad_s", "max_swa_rad", "disturbance_corr_time_s", "eps_column_inertia_kg_m2",
                "eps_max_torque_nm", "eps_kp_nm_rad"):
        positive("actuator", key)
    for key in ("eps_damping_nms_rad", "eps_coulomb_friction_nm", "eps_ki_nm_rad_s", "eps_kd_nms_rad"):
        positive("actuator", key, allow_zero=True)
    if cfg.actuator.substeps < 1:
        raise SimcarError(f"config [actuator] substeps = {cfg.actuator.substeps} must be >= 1")
    if not 1 <= cfg.control.solver_substeps <= 64:
        raise SimcarError(f"config [control] solver_substeps = {cfg.control.solver_substeps} must be between 1 and 64")
    for key in ("control_period_s", "physics_hz", "lookahead_min_m", "max_planned_lateral_accel_m_s2"):
        positive("control", key)
    positive("control", "lookahead_time_s", allow_zero=True)
    positive("control", "curvature_preview_s", allow_zero=True)
    physics_steps_per_tick(cfg.control.control_period_s, cfg.control.physics_hz)
    for key in ("max_compensation_rad", "max_compensation_rate_rad_s", "max_abs_prediction_rad"):
        positive("compensator", key)
    positive("compensator", "transfer_time_constant_s", allow_zero=True)
    for key in ("max_prediction_residual_rad", "residual_time_constant_s"):
        positive("compensator", key)
    for key in ("spread_full_authority_rad", "spread_zero_authority_rad", "range_margin_std",
                "authority_time_constant_s", "prediction_filter_time_constant_s", "prediction_deadband_rad"):
        positive("compensator", key, allow_zero=True)
    c = cfg.compensator
    if c.spread_zero_authority_rad and c.spread_zero_authority_rad <= c.spread_full_authority_rad:
        raise SimcarError(f"config [compensator] spread_zero_authority_rad = {c.spread_zero_authority_rad} must be "
                          f"above spread_full_authority_rad = {c.spread_full_authority_rad}, or 0 (off)")
    for key in ("max_lateral_error_m", "max_roll_pitch_rad", "max_duration_s", "stall_time_s"):
        positive("run", key)
    choice("vehicle", "tyre_model", TYRE_MODELS)
    choice("vehicle", "suspension", SUSPENSIONS)
    choice("vehicle", "tyre_loads", TYRE_LOADS)
    for key in ("ride_frequency_front_hz", "ride_frequency_rear_hz", "suspension_damping_ratio", "bump_travel_m",
                "cornering_stiffness_peak_load_ratio"):
        positive("vehicle", key)
    for key in ("anti_roll_front_n_m", "anti_roll_rear_n_m", "pneumatic_trail_m"):
        positive("vehicle", key, allow_zero=True)
    if cfg.vehicle.pneumatic_trail_m > cfg.vehicle.trail_m:
        raise SimcarError(f"config [vehicle] pneumatic_trail_m = {cfg.vehicle.pneumatic_trail_m} must not exceed "
                          f"trail_m = {cfg.vehicle.trail_m} (it is the pneumatic part of it)")
    if cfg.vehicle.suspension == "raycast" and cfg.vehicle.tyre_model != "fiala":
        raise SimcarError('config [vehicle] suspension = "raycast" needs tyre_model = "fiala" (its tyre forces); '
                          'set one of them ("rigid" or "fiala")')
    choice("control", "tracker", TRACKERS)
    choice("sensors", "preset", SENSOR_PRESETS)
    if not 0.0 <= cfg.sensors.noise_scale <= 10.0:
        raise SimcarError(f"config [sensors] noise_scale = {cfg.sensors.noise_scale} must be between 0 and 10")
    if cfg.mpc.horizon_ticks < 1 or cfg.mpc.horizon_ticks > 200:
        raise SimcarError(f"config [mpc] horizon_ticks = {cfg.mpc.horizon_ticks} must be between 1 and 200")
    for key in ("q_lateral", "q_heading", "r_reference", "actuator_dead_time_s", "actuator_lag_tau_s"):
        positive("mpc", key, allow_zero=True)
    for key in ("r_rate", "cg_to_rear_axle_m", "yaw_inertia_kg_m2", "actuator_gain", "model_mass_kg",
                "model_cornering_stiffness_front_n_rad", "model_cornering_stiffness_rear_n_rad"):
        positive("mpc", key)
    for key in ("residual_spread_full_factor", "residual_spread_zero_factor", "residual_authority_time_constant_s",
                "residual_accuracy_time_constant_s"):
        positive("mpc", key, allow_zero=True)
    if not 0.0 < cfg.mpc.residual_accuracy_margin <= 1.0:
        raise SimcarError(f"config [mpc] residual_accuracy_margin = {cfg.mpc.residual_accuracy_margin} must be in "
                          "(0, 1] (a share of the identified model's squared error)")
    if cfg.mpc.residual_spread_zero_factor and cfg.mpc.residual_spread_zero_factor <= cfg.mpc.residual_spread_full_factor:
        raise SimcarError(f"config [mpc] residual_spread_zero_factor = {cfg.mpc.residual_spread_zero_factor} must be "
                          f"above residual_spread_full_factor = {cfg.mpc.residual_spread_full_factor}, or 0 (off)")
    if not 0.0 <= cfg.mpc.actuator_residual_gain <= 1.0:
        raise SimcarError(f"config [mpc] actuator_residual_gain = {cfg.mpc.actuator_residual_gain} must be in [0, 1]")
    if cfg.mpc.cg_to_rear_axle_m >= cfg.vehicle.wheelbase_m:
        raise SimcarError(f"config [mpc] cg_to_rear_axle_m = {cfg.mpc.cg_to_rear_axle_m} must be below the "
                          f"wheelbase ({cfg.vehicle.wheelbase_m} m)")
    choice("actuator", "model", ACTUATOR_MODELS)
    if cfg.actuator.model == "eps" and cfg.vehicle.tyre_model != "fiala":
        raise SimcarError('config [actuator] model = "eps" needs the tyre forces of [vehicle] tyre_model = '
                          '"fiala"; set one of them ("dead_time" or "fiala")')
    if cfg.actuator.model == "eps" and cfg.physics_steps_per_tick % cfg.actuator.substeps:
        raise SimcarError(f"config [actuator] substeps = {cfg.actuator.substeps} must divide the "
                          f"{cfg.physics_steps_per_tick} physics steps per control period for the EPS")
