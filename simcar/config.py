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
WORLD_PRESETS = ("nominal", "everyday", "adverse")


def within(default: Any, lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False) -> Any:
    """A field whose value must lie in [lo, hi] (an open end excludes it); `validate` checks it."""
    return field(default=default, metadata={"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open})


def positive(default: Any) -> Any:
    """A field whose value must be > 0."""
    return within(default, 0, math.inf, lo_open=True)


def non_negative(default: Any) -> Any:
    """A field whose value must be >= 0."""
    return within(default, 0, math.inf)


def one_of(choices: tuple[str, ...], default: str) -> Any:
    """A field whose value must be one of `choices`."""
    return field(default=default, metadata={"choices": choices})



@dataclass(frozen=True)
class VehicleParams:
    """The MKZ-like car (Dataspeed dbw_mkz constants)."""

    wheelbase_m: float = positive(2.85)
    track_m: float = positive(1.58)
    wheel_radius_m: float = positive(0.33)
    mass_kg: float = positive(1736.0)
    """The plant's whole mass (the URDF's 1736 kg: a curb weight with a driver); another value scales the
    body's mass and inertia (a payload of people and luggage, +80 to +400 kg on an MKZ). The controllers
    are told `[mpc] model_mass_kg` instead. Wheelbase and track must be the URDF's."""
    steering_ratio: float = positive(14.8)
    max_swa_rad: float = positive(8.2)
    max_drive_torque_nm: float = positive(1800.0)
    """Total front-axle drive torque at full throttle (~3 m/s^2 on the flat)."""
    max_brake_torque_nm: float = positive(6000.0)
    """Total brake torque over the four wheels at full brake (~1 g)."""
    tyre_friction: float = positive(1.0)
    """Coulomb friction coefficient, tyre on road (dry asphalt ~1.0); also the tyre model's mu."""
    steer_joint_force_nm: float = positive(4000.0)
    """Torque the steering joints' position motors may use to follow the steering."""
    tyre_model: str = one_of(TYRE_MODELS, "fiala")
    """"fiala" (default): lateral tyre forces from slip (simcar.plant.tyres), the contact carries only
    the longitudinal force; "contact": PyBullet's Coulomb contact does it all (a no-slip car:
    understeer ~0 deg/g; examples/first_landing_plant.toml)."""
    cornering_stiffness_front_n_rad: float = positive(1.2e5)
    """Front axle cornering stiffness (both tyres). Mid-size sedan values are 1e5-1.6e5 N/rad per
    axle (Rajamani, Vehicle Dynamics and Control, 2nd ed., ch. 2-3); Apollo's MKZ lateral
    controller uses 155 495 N/rad on each axle (modules/control/conf/control_conf.pb.txt, cf/cr)."""
    cornering_stiffness_rear_n_rad: float = positive(1.4e5)
    """Rear axle cornering stiffness (both tyres); above the front's, as on a front-heavy FWD sedan,
    for a mildly understeering car (~1.6 deg/g with the URDF's axle loads)."""
    relaxation_length_m: float = positive(0.4)
    """Tyre lateral relaxation length: travel over which a slip builds its force (passenger-car
    tyres ~0.3-0.6 m; Pacejka, Tire and Vehicle Dynamics, 3rd ed., sec. 7.2)."""
    # aligning moment and the power steering
    trail_m: float = positive(0.045)
    """Pneumatic plus mechanical trail: aligning moment arm of the front lateral force
    (passenger cars ~0.03-0.05 m; Gillespie, Fundamentals of Vehicle Dynamics, ch. 8)."""
    power_assist_ratio: float = within(0.8, 0, 1, hi_open=True)
    """Share of the column load the electric power steering's motor carries: the EPS turns a
    torque demand T into T / (1 - ratio) on the column."""
    column_damping_nms_rad: float = non_negative(0.35)
    """Viscous damping of the steering column in the `[actuator] model = "dead_time"` torque signal."""
    # the running gear (simcar.plant.suspension)
    suspension: str = one_of(SUSPENSIONS, "raycast")
    """"rigid": the sphere wheels roll on the road and PyBullet's contacts carry the loads (kept as a
    preset beside the raycast car); "raycast": one ray per wheel finds the road and a spring-damper
    strut carries the corner, the wheels only show (simcar.plant.suspension); needs the "fiala" tyres."""
    ride_frequency_front_hz: float = positive(1.3)
    """Raycast car: the front corners' natural frequency on their springs (passenger cars ~1.0-1.5 Hz,
    front below rear for a flat ride; Gillespie, Fundamentals of Vehicle Dynamics, ch. 5)."""
    ride_frequency_rear_hz: float = positive(1.45)
    """Raycast car: the rear corners' natural frequency on their springs."""
    suspension_damping_ratio: float = positive(0.35)
    """Raycast car: the struts' damping as a share of critical (passenger cars 0.2-0.4; Gillespie, ch. 5)."""
    bump_travel_m: float = positive(0.08)
    """Raycast car: strut compression from the static height to the bump stop (m)."""
    anti_roll_front_n_m: float = non_negative(14000.0)
    """Raycast car: front anti-roll bar as a wheel rate on the left-right compression difference (N/m),
    sized for a roll gradient of about 4 deg/g (passenger cars ~3-7 deg/g; Gillespie, ch. 8)."""
    anti_roll_rear_n_m: float = non_negative(5000.0)
    """Raycast car: rear anti-roll bar, as the front's (the front carries about 60 % of the roll
    stiffness, as on a front-heavy sedan)."""
    cornering_stiffness_peak_load_ratio: float = positive(2.0)
    """Raycast car: the tyre's cornering stiffness follows Pacejka's K(Fz) = c1 sin(2 atan(Fz / c2)),
    c2 this many times the static load (Magic Formula's p_Ky2, about 1.5-2.5 for passenger-car
    tyres; Pacejka, Tire and Vehicle Dynamics, 3rd ed., sec. 4.3.2), c1 giving the stated cornering
    stiffness at the static load."""
    pneumatic_trail_m: float = non_negative(0.03)
    """Raycast car: the part of trail_m that is the tyre's pneumatic trail; it shrinks to 0 at full
    sliding (Fiala's brush model, Pacejka sec. 3.2.3) and changes side in reverse; the rest of
    trail_m is the mechanical (caster) trail."""
    tyre_loads: str = one_of(TYRE_LOADS, "strut")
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

    model: str = one_of(ACTUATOR_MODELS, "eps")
    """"eps" (default): after the dead time, an electric power steering (simcar.plant.eps) moves the
    column against the front tyres' aligning moment (needs `[vehicle] tyre_model = "fiala"`); lag and
    backlash are then unused, the rate limit caps the column speed. "dead_time": a transport
    delay -> rate limit -> lag -> backlash, no load (with dead_time_s = 0.2 and `[vehicle] tyre_model =
    "contact"`: examples/first_landing_plant.toml)."""
    dead_time_s: float = non_negative(0.15)
    """Pure transport delay before the actuator (s; 3 control ticks, 12 FIFO substeps). With the EPS's
    lag and compliance it is what `simcar analyze` measures as the paper's delay (tau_hat 0.2 s);
    the "dead_time" model needs 0.2 s for the same tau_hat."""
    lag_tau_s: float = non_negative(0.0)
    rate_limit_rad_s: float = positive(7.0)
    """Steering-wheel rate limit (the "eps" model: the assist motor's top column speed); Apollo's
    MKZ vehicle_param gives max_steer_angle_rate 6.98 rad/s (400 deg/s)."""
    max_swa_rad: float = positive(8.2)
    backlash_rad: float = non_negative(0.0)
    disturbance_std_rad: float = non_negative(0.04)
    """Std of the "dead_time" model's OU disturbance on its output angle."""
    disturbance_corr_time_s: float = positive(0.5)
    measurement_noise_std_rad: float = non_negative(0.004)
    substeps: int = within(4, 1, 1000)
    """Steps per control period of the dead-time FIFO (and the "dead_time" lag and rate limit); with the
    EPS it must divide the physics steps per control period (4 at 80 Hz)."""
    ideal: bool = False
    eps_disturbance_std_rad: float = non_negative(0.01)
    """Std of the "eps" model's OU disturbance, added to the EPS's reference (the random part
    of the error; the EPS's own tracking error is the deterministic part)."""
    eps_column_inertia_kg_m2: float = positive(0.06)
    """Column inertia at the steering wheel: wheel ~0.03-0.04 kg m^2 plus the assist motor's rotor
    through its worm gear."""
    eps_damping_nms_rad: float = non_negative(2.0)
    """Column damping at the steering wheel, mostly the motor's back-EMF through the gear (with
    kp and the inertia: a damping ratio of ~0.4; the lag it adds is about b (1 - assist) / kp)."""
    eps_coulomb_friction_nm: float = non_negative(2.0)
    """Column and rack Coulomb friction at the steering wheel (~1-2 N m in column EPS systems)."""
    eps_max_torque_nm: float = positive(8.0)
    """Limit of the position loop's torque demand (Dataspeed dbw_mkz SteeringCmd torque range
    +-8 N m); the column gets it divided by (1 - power_assist_ratio)."""
    eps_kp_nm_rad: float = positive(20.0)
    """Position loop: torque demand per rad of steering-wheel angle error; with the assist, the column
    stiffness kp / (1 - assist) = 100 N m/rad against the aligning moment (~0.09 rad of steering-wheel
    deflection at 3000 N of front lateral force)."""
    eps_ki_nm_rad_s: float = non_negative(0.0)
    """Position loop: torque demand per rad s of integrated error (held while saturated)."""
    eps_kd_nms_rad: float = non_negative(0.0)
    """Position loop: torque demand per rad/s of column rate (on the measured rate)."""


@dataclass(frozen=True)
class ControlParams:
    """Planning layer (the preview tracker, simcar/control/tracker.py) and drive-by-wire layer at 20 Hz."""

    control_period_s: float = positive(0.05)
    physics_hz: float = positive(80.0)
    """Rate of the plant's own per-step work (s^-1): tyre forces, struts, the EPS column. A control
    period must be a whole number of these steps."""
    solver_substeps: int = within(6, 1, 64)
    """Bullet's integration steps per physics step (the tyre and strut forces held over them): the body's
    motion is integrated at physics_hz x solver_substeps (480 Hz). The pair is the convergence study's
    choice (tools/convergence_study.py, docs/convergence.md): every headline figure within 1 % of 960 Hz
    but the MPC's max error (+1.3 %, Bullet's own body step), all within the fallback rule's 3 % and 1
    percentage point of change against the baseline, at the lowest cost."""
    lookahead_min_m: float = positive(3.0)
    lookahead_time_s: float = non_negative(1.0)
    """Feedback preview distance Ld = max(lookahead_min_m, lookahead_time_s * v)."""
    curvature_preview_s: float = non_negative(0.2)
    """The path curvature fed forward is read this far ahead (0: at the car's own position).
    The three tracker defaults are the tracker rule's choice on the ideal actuator among the settings
    with which the delayed car completes every tuning run up to 0.3 s dead time
    (simcar/experiments/tuning.py, run by tools/tune_tracker.py on the RFS training roads), frozen."""
    yaw_rate_feedback_gain: float = non_negative(0.0)
    """Dataspeed YawControl's optional feedback on measured yaw rate (rad of swa per rad/s)."""
    speed_kp: float = non_negative(0.35)
    """Throttle (or brake) fraction per m/s of speed error."""
    speed_ki: float = non_negative(0.08)
    """Throttle fraction per m of integrated speed error."""
    max_planned_lateral_accel_m_s2: float = positive(5.0)
    """A speed profile scaled up (collect, sweep) is lowered in curves to stay below this."""
    speed_preview_s: float = non_negative(1.0)
    """The speed target is read this far ahead along the path."""
    min_speed_for_yaw_m_s: float = positive(0.5)
    tracker: str = one_of(TRACKERS, "preview")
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

    horizon_ticks: int = within(25, 1, 200)
    """Prediction horizon after the dead time, in control ticks (25: 1.25 s)."""
    q_lateral: float = non_negative(1.0)
    """Weight of the squared lateral error (per m^2), each predicted tick."""
    q_heading: float = non_negative(10.0)
    """Weight of the squared heading error (per rad^2), each predicted tick."""
    r_rate: float = positive(0.03)
    """Weight of the squared change of the steering-wheel command per tick (per rad^2)."""
    r_reference: float = non_negative(0.001)
    """Weight of the squared distance of the command from the steady-state steering for the path's
    curvature (per rad^2 of steering-wheel angle). The three weights are the tracker rule's choice over
    simcar.experiments.tuning.MPC_GRID on the training roads with the identified actuator at the default
    dead time under the default rtk_ins sensors (tools/tune_mpc.py --config examples/rtk_ins.toml
    --weights-only, score 1.611: simcar/data/tuning/mpc_rtk_ins.json; on the ideal actuator the same), then
    frozen. With ideal sensors `simcar compare` reads that world's own choice (mpc.json: q_heading 0.3,
    r_rate 0.003, r_reference 0.0001)."""
    cg_to_rear_axle_m: float = positive(1.62)
    """The model's centre of mass ahead of the rear axle (the URDF body's 1.62 m)."""
    model_mass_kg: float = positive(1736.0)
    """The mass the controllers' model of the car assumes (the spec sheet's curb weight with a driver;
    the plant's own mass is its URDF's)."""
    model_cornering_stiffness_front_n_rad: float = positive(93800.0)
    model_cornering_stiffness_rear_n_rad: float = positive(103700.0)
    """The axle cornering stiffnesses the controllers are told (the MPC, the model-based compensator,
    the preview tracker's understeer feedforward, the state estimator): `simcar identify`'s fit on the
    training runs of the default collection driven with exact sensors (`simcar collect --sensors ideal`:
    a calibration drive with test-grade instruments; R^2 0.95 lateral force, 0.80 yaw moment; an
    understeer gradient of 1.84 deg/g, the skidpad measures 1.87), never `[vehicle]`'s, which are the
    plant's and which a real car does not tell. On the default `rtk_ins` collection the same fit gives
    7.35e4 / 7.54e4 N/rad (R^2 0.91 / 0.56: the noisy slip angles bias it soft); compare's
    `mpc_reidentified` row shows what telling that costs. `simcar identify` prints the lines for another
    plant."""
    yaw_inertia_kg_m2: float = positive(3000.0)
    """The model's yaw moment of inertia (the URDF's body 2773 kg m^2 plus the wheels and knuckles)."""
    actuator_dead_time_s: float = non_negative(0.1)
    """The actuator model the MPC is told: dead time (rounded to whole control ticks)."""
    actuator_lag_tau_s: float = non_negative(0.107833)
    """... first-order lag time constant (s)."""
    actuator_gain: float = positive(0.978804)
    """... static gain (measured angle per commanded angle). The three defaults are the same exact-sensor
    calibration drive's fit (1.75 ticks of dead time, rounded to 2,
    a 0.108 s lag and a gain of 0.979: RMSE 0.0197 rad against 0.0317 for the best pure delay, 3 ticks);
    the EPS's compliance and lag trade against part of the 0.15 s dead time. On the ideal actuator the
    MPC is told the ideal model."""
    actuator_residual_model: str = ""
    """A model folder from `simcar train LOGS --residual-of actuator.json`: the learned error of the
    identified actuator model at the end of the pipeline, subtracted from the MPC's rolled-forward
    road-wheel angle each tick ("": none)."""
    actuator_residual_gain: float = within(1.0, 0, 1)
    """How much of the learned residual is taken off (0: none, 1: all). `simcar compare` uses the gain
    rule's choice from {0, 0.25, 0.5, 0.75, 1} on the training roads (tools/tune_mpc.py), so that a
    residual that does harm there is switched off."""
    residual_spread_full_factor: float = non_negative(1.0)
    residual_spread_zero_factor: float = non_negative(3.0)
    """The residual's online guard (simcar.control.authority): full authority while its members' spread
    stays below full_factor times the 99th percentile of their spread on the validation runs (stored
    with the model), none from zero_factor times it, linear between; 0 for zero_factor turns it off.
    Where the residual is asked about what it was not trained on, its members disagree and the MPC falls
    back to the identified model."""
    residual_accuracy_time_constant_s: float = non_negative(4.0)
    residual_accuracy_margin: float = within(0.3, 0, 1, lo_open=True)
    """The residual's accuracy guard: each prediction is scored on the steering-wheel angle measured a
    dead time later, the squared errors of the identified model alone and with the residual averaged
    over this time constant (s; 0 turns the guard off); full authority while the residual cuts that
    error by at least `margin` (a share), none where it does not cut it. (The first choice, 2 s and
    0.1, let an unreliable residual flicker in and out on crest_road and raise the MPC's oscillation
    by 15 %; these values and the 1 s lag below were set after that, so crest_road no longer tests
    them blind: docs/design.md, Pitfalls.)"""
    residual_authority_time_constant_s: float = non_negative(1.0)
    """The guards' factor follows its target through a first-order lag of this time constant (s)."""
    adapt_online: bool = False
    """Refit the told actuator's lag and gain and the told car's axle cornering stiffnesses while driving
    (simcar.control.model_adaptation: recursive least squares with forgetting from the measured response,
    bounded, used only while it predicts the measured response better than the told model)."""
    adaptation_memory_s: float = within(10.0, 0.5, 600.0)
    """The online fits' memory: the forgetting factor is exp(-control period / memory) per tick (s)."""
    adaptation_margin: float = within(0.1, 0, 1, lo_open=True)
    """An online fit is used only while its running mean-square prediction error is below (1 - margin)
    times the told model's."""


@dataclass(frozen=True)
class CompensatorParams:
    """Eq. (5) of the paper: PI on straight road, PD in curves, on the predicted error."""

    kp: float = non_negative(0.5)
    ki: float = non_negative(0.0)
    kd: float = non_negative(0.05)
    """kp, ki, kd chosen by tools/tune_compensator.py (the gain rule of simcar/experiments/tuning.py
    on the RFS training roads, default plant and model), then frozen: score 1.755 (2.0 = no change);
    the grid is flat there (kp 0.5 with ki 0 scores 1.756 at kd 0.02 and 1.758 at kd 0, with ki 0.5
    1.759-1.760), so the integral and derivative terms buy next to nothing on this plant."""
    yaw_rate_threshold_rad_s: float = non_negative(math.radians(2.0))
    max_compensation_rad: float = positive(1.5)
    """Authority: |compensation| at the steering wheel never exceeds this."""
    max_compensation_rate_rad_s: float = positive(10.0)
    """Authority: the compensation changes by at most this per second."""
    max_abs_prediction_rad: float = positive(3.0)
    """Predictions beyond this (or NaN/inf) are rejected and count as faults."""
    transfer_time_constant_s: float = non_negative(0.25)
    """Bumpless PI/PD switch: the output difference at a switch decays with this time constant."""
    max_prediction_residual_rad: float = positive(0.5)
    """Prediction monitor: the compensation is zero while the smoothed RMS residual of the
    predictions against what happened (`LearnedCompensator`) exceeds this."""
    residual_time_constant_s: float = positive(0.5)
    """Smoothing time constant of the prediction monitor's residual."""
    spread_full_authority_rad: float = non_negative(0.03)
    spread_zero_authority_rad: float = non_negative(0.0)
    """Authority by ensemble disagreement: full while the members' spread (std) of the prediction is
    below the first, none above the second, linear between; spread_zero_authority_rad = 0 turns it off."""
    range_margin_std: float = non_negative(0.0)
    """Authority by input range: none once a feature lies this many training standard deviations
    outside its training range, linear from full at the range's edge; 0 turns it off."""
    prediction_filter_time_constant_s: float = non_negative(0.1)
    """First-order low-pass on the predicted error before the eq. (5) stage (0: none)."""
    prediction_deadband_rad: float = non_negative(0.04)
    """The (filtered) prediction shrinks towards zero by this much before the stage (soft deadband,
    0: none): errors the size of the unpredictable actuator noise get no compensation."""
    authority_time_constant_s: float = non_negative(0.25)
    """The authority factor follows its target through a first-order lag of this time constant."""


@dataclass(frozen=True)
class SensorParams:
    """What the controllers see of the car (simcar.sensing): the sensor set and the state estimator."""

    preset: str = one_of(SENSOR_PRESETS, "rtk_ins")
    """"ideal": the plant's exact state, no latency (the oracle); "rtk_ins": RTK GNSS/INS pose, MEMS IMU,
    wheel speeds and steering sensor, through the state estimator; "gnss_mems": a cheaper GNSS
    receiver and automotive IMU (simcar.sensing.sensors.PRESETS gives each figure and its source)."""
    noise_scale: float = within(1.0, 0, 10)
    """Every noise, bias and drift std of the preset times this (0: exact values with the preset's
    rate and latency)."""
    estimate_side_force: bool = False
    """The state estimator also estimates a lateral acceleration that the told car's tyres do not explain
    (a side wind, a crossfall; simcar.sensing.estimator), so that such a force does not bias its vy. Off
    by default: every stored table and model was made without it; compare's `mpc_adaptive` rows turn it on."""


@dataclass(frozen=True)
class WorldParams:
    """The car and road the plant is, drawn from a distribution (simcar.plant.world); the controllers
    never read this table: they keep the car they were told (`[mpc]`, the identified files)."""

    preset: str = one_of(WORLD_PRESETS, "nominal")
    """"nominal": the car of `[vehicle]` on a dry, still road (one plant); "everyday": passengers and
    luggage, tyres +-20 %, roads of friction 0.7-1.0, wind to 8 m/s with gusts; "adverse": a wet road
    (0.4-0.7), wind of 10-15 m/s, worn tyres (simcar.plant.world.PRESETS gives each range and its source)."""
    plant: int = within(0, 0, 1_000_000)
    """Which draw of the preset this run's plant is (plant 0, 1, ...; `compare --plants N` drives 0..N-1)."""
    seed: int = within(0, 0, 2147482648)
    """The draws' seed, apart from `[run] seed` (the noise): the same plant index gives the same car."""
    wet_from_m: float = within(-1.0, -1, 1e6)
    """Distance along the path (m) from which the road is wet (`wet_friction`); negative: nowhere."""
    wet_friction: float = within(0.6, 0.05, 1.5)
    """The wet part's peak friction (the dry road's is the draw's, 1.0 on "nominal")."""
    split_friction: float = within(-1.0, -1, 1.5)
    """The dry road's peak friction left of the path (a split between lanes, the "mu-split" of braking
    tests: the left wheels on it while the car follows the path, each wheel read where it is); negative:
    the same as the right."""


@dataclass(frozen=True)
class RunParams:
    """Run-level settings: start, limits that end a run early, seed."""

    seed: int = within(0, 0, 2147482648)
    initial_speed_m_s: float = within(-1.0, -1, 70)
    """Speed at the start; negative means the track's speed at s = 0."""
    max_lateral_error_m: float = positive(3.0)
    """A run whose |lateral error| exceeds this has left the road and stops."""
    max_roll_pitch_rad: float = positive(0.8)
    """A run whose roll or pitch exceeds this has rolled over and stops."""
    max_duration_s: float = positive(300.0)
    stall_time_s: float = positive(10.0)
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
    world: WorldParams = field(default_factory=WorldParams)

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
            "compensator": CompensatorParams, "run": RunParams, "mpc": MpcParams, "sensors": SensorParams,
            "world": WorldParams}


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


def _bound_error(section: str, key: str, value: Any, meta: dict[str, Any]) -> str | None:
    """The one-line complaint about `value` against a field's metadata, or None when it is in range."""
    if "choices" in meta:
        if value in meta["choices"]:
            return None
        return f"config [{section}] {key} = {value!r} is unknown; choose one of {', '.join(meta['choices'])}"
    lo, hi, lo_open, hi_open = meta["lo"], meta["hi"], meta["lo_open"], meta["hi_open"]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"config [{section}] {key} = {value!r} must be a number"
    if (value > lo or (value == lo and not lo_open)) and (value < hi or (value == hi and not hi_open)):
        return None
    if hi == math.inf:
        return f"config [{section}] {key} = {value} is impossible; it must be {'>' if lo_open else '>='} {lo}"
    return (f"config [{section}] {key} = {value} must be in {'(' if lo_open else '['}{lo}, {hi}"
            f"{')' if hi_open else ']'}")


def validate(cfg: SimConfig) -> None:
    """Raise SimcarError for impossible parameter values: every field's own bounds (its metadata), then
    what the fields must satisfy together."""
    for section in _CLASSES:
        params = getattr(cfg, section)
        for f in dataclasses.fields(params):
            if f.metadata:
                error = _bound_error(section, f.name, getattr(params, f.name), f.metadata)
                if error:
                    raise SimcarError(error)
    v, a, c = cfg.vehicle, cfg.actuator, cfg.compensator
    physics_steps_per_tick(cfg.control.control_period_s, cfg.control.physics_hz)
    if c.spread_zero_authority_rad and c.spread_zero_authority_rad <= c.spread_full_authority_rad:
        raise SimcarError(f"config [compensator] spread_zero_authority_rad = {c.spread_zero_authority_rad} must be "
                          f"above spread_full_authority_rad = {c.spread_full_authority_rad}, or 0 (off)")
    if v.pneumatic_trail_m > v.trail_m:
        raise SimcarError(f"config [vehicle] pneumatic_trail_m = {v.pneumatic_trail_m} must not exceed "
                          f"trail_m = {v.trail_m} (it is the pneumatic part of it)")
    if v.suspension == "raycast" and v.tyre_model != "fiala":
        raise SimcarError('config [vehicle] suspension = "raycast" needs tyre_model = "fiala" (its tyre forces); '
                          'set one of them ("rigid" or "fiala")')
    if a.max_swa_rad != v.max_swa_rad:
        raise SimcarError(f"config [actuator] max_swa_rad = {a.max_swa_rad} must equal [vehicle] max_swa_rad = "
                          f"{v.max_swa_rad} (the steering's one end stop); set both")
    m = cfg.mpc
    if m.residual_spread_zero_factor and m.residual_spread_zero_factor <= m.residual_spread_full_factor:
        raise SimcarError(f"config [mpc] residual_spread_zero_factor = {m.residual_spread_zero_factor} must be "
                          f"above residual_spread_full_factor = {m.residual_spread_full_factor}, or 0 (off)")
    if m.cg_to_rear_axle_m >= v.wheelbase_m:
        raise SimcarError(f"config [mpc] cg_to_rear_axle_m = {m.cg_to_rear_axle_m} must be below the "
                          f"wheelbase ({v.wheelbase_m} m)")
    if a.model == "eps" and v.tyre_model != "fiala":
        raise SimcarError('config [actuator] model = "eps" needs the tyre forces of [vehicle] tyre_model = '
                          '"fiala"; set one of them ("dead_time" or "fiala")')
    if a.model == "eps" and cfg.physics_steps_per_tick % a.substeps:
        raise SimcarError(f"config [actuator] substeps = {a.substeps} must divide the "
                          f"{cfg.physics_steps_per_tick} physics steps per control period for the EPS")
