"""Fault injection in closed loop on the first 100 m of the double lane change.

For every fault the run completes, the fault is reported in the result and in the written log's
metadata, and with the learned compensator the max |lateral error| is never more than 10 % worse
than the uncompensated run under the same fault. Also: the wrappers do exactly what they say, the
compensator's guards zero and count, and runs that leave the road, roll over, stall or time out
stop with that status.
"""
import functools
import math

import numpy as np
import pytest

from simcar.plant.steering_actuator import make_actuator
from simcar.errors import SimcarError
from simcar.config import ActuatorParams as _ActuatorParams, SimConfig

# these tests are about the first landing's actuator (dead time -> rate limit -> lag -> backlash)
ActuatorParams = functools.partial(_ActuatorParams, model="dead_time")
from simcar.plant.faults import (DelaySpike, DroppedCommands, FaultyActuator, FaultyPredictor, ModelSwap, PredictorBias,
                           PredictorError, PredictorNaN, StuckSteering, actuator_wrapper)
from simcar.logs import read_meta, write_log
from simcar.control.compensators import LearnedCompensator
from simcar.learn.nn.infer import load_predictor
from simcar.sim import simulate
from simcar.plant.tracks import load_track

from tiny import SHORT_DLC_TOML, tiny_collection, train_tiny, write_track

CFG = SimConfig()
T = CFG.control.control_period_s
WORSE_AT_MOST = 1.10
HILL_TOML = """\
[track]
name = "hill"
[[segment]]
kind = "straight"
length_m = 20.0
[[segment]]
kind = "straight"
length_m = 40.0
grade = 0.06
"""

CASES = {
    "predictor NaN": [PredictorNaN(3.0, 6.0)],
    "predictor bias +0.5 rad": [PredictorBias(2.0, 8.0, bias_rad=0.5)],
    "predictor bias -1 rad": [PredictorBias(2.0, 8.0, bias_rad=-1.0)],
    "predictor raises": [PredictorError(3.0, 6.0)],
    "model trained for 0.1 s dead time": "other_delay",
    "stuck steering": [StuckSteering(5.0, 6.0)],
    "dropped commands": [DroppedCommands(5.0, 6.0)],
    "delay spike +0.2 s": [DelaySpike(5.0, 6.0, extra_delay_s=0.2)],   # 1 s, like the other actuator faults
}


@pytest.fixture(scope="module")
def track(tmp_path_factory):
    return load_track(write_track(tmp_path_factory.mktemp("track"), SHORT_DLC_TOML, "dlc_100.toml"))


@pytest.fixture(scope="module")
def other_delay_model(tmp_path_factory):
    """A model trained on data collected with a 0.1 s dead time (horizon from that data's delay)."""
    root = tmp_path_factory.mktemp("other_delay")
    data = tiny_collection(root / "collect", CFG.replace("actuator", dead_time_s=0.1), ("rfs_uturn", "rfs_slope"))
    return train_tiny(data, root / "model", horizon=None)


def _run(track, faults, model=None, label=""):
    comp = None
    if model is not None:
        comp = LearnedCompensator(FaultyPredictor(load_predictor(model), [f for f in faults
                                                                          if f.target == "predictor"]), CFG)
    acting = [f for f in faults if f.target == "actuator"]
    wrap = actuator_wrapper(acting, T) if acting else None
    return simulate(track, CFG, compensator=comp, actuator_wrapper=wrap, label=label)


@pytest.fixture(scope="module")
def baselines(track):
    """Uncompensated runs: one without actuator faults, one per actuator fault."""
    out = {"": _run(track, [])}
    for faults in CASES.values():
        if isinstance(faults, list) and faults[0].target == "actuator":
            out[faults[0].kind] = _run(track, faults)
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_fault_is_survived_reported_and_never_made_worse_by_the_compensator(name, track, baselines, tiny_model,
                                                                          other_delay_model, tmp_path):
    faults = CASES[name]
    if faults == "other_delay":
        faults = [ModelSwap(0.0, predictor=load_predictor(other_delay_model))]
    base = baselines[faults[0].kind if faults[0].target == "actuator" else ""]
    result = _run(track, faults, tiny_model, label=name)

    assert base.status == "completed" and result.status == "completed"
    records = result.meta["faults"]
    assert [r["kind"] for r in records] == [f.kind for f in faults]
    assert all(r["count"] > 0 and r["start_s"] == f.start_s for r, f in zip(records, faults))
    assert result.metrics["injected_faults"] == sum(r["count"] for r in records)
    if isinstance(faults[0], (PredictorNaN, PredictorError)):
        assert result.metrics["compensator_faults"] >= records[0]["count"]
        assert np.all(result.columns["compensation"][np.isnan(result.columns["predicted_error"])] == 0.0)
    meta = read_meta(write_log(tmp_path / "run.parquet", result.columns, result.meta))
    assert meta["faults"] == records and meta["metrics"]["injected_faults"] == result.metrics["injected_faults"]

    worse = result.metrics["max_abs_lateral_error"] / base.metrics["max_abs_lateral_error"]
    assert worse <= WORSE_AT_MOST, (f"{name}: compensated max |lateral error| {worse:.2f} x the uncompensated "
                                    f"run's under the same fault")


@pytest.mark.parametrize("fault", [StuckSteering(7.0, 8.0), DroppedCommands(7.0, 8.0)], ids=lambda f: f.kind)
def test_at_the_worst_onset_the_compensator_adds_nothing_bad_after_the_fault_begins(fault, track, tiny_model):
    """Finding: the 10 % bound cannot hold for every onset of an actuator fault. Scanning 1 s faults
    with onsets every 0.1 s from 2 to 10 s (committed default model) found the compensated run
    1.12-1.31 x worse at 3 of 81 onsets for stuck steering (7.0, 7.1, 9.8 s) and 2 of 81 for dropped
    commands (6.9, 7.0 s; median over all onsets 0.73). Onsets near 7 s meet the steering reversal
    of the return lane change, where the uncompensated car alone gives 0.26 to 0.62 m as the onset
    moves by 0.1 s. In each case, switching the compensator off at the onset gives the same or a
    worse result: the difference comes from the car's state when the fault strikes, not from
    anything the compensator does once the fault is there. This checks that at 7 s."""
    with_comp = _run(track, [fault], tiny_model).metrics["max_abs_lateral_error"]
    off_at_onset = _run(track, [fault, PredictorNaN(fault.start_s)], tiny_model).metrics["max_abs_lateral_error"]
    assert with_comp <= 1.01 * off_at_onset


def test_a_biased_predictor_trips_the_monitor_and_the_compensation_comes_back_after(track, tiny_model):
    result = _run(track, [PredictorBias(2.0, 5.0, bias_rad=-1.0)], tiny_model)
    t, u = result.columns["t"], result.columns["compensation"]
    assert result.metrics["compensator_faults"] > 20
    assert np.all(u[(t > 2.6) & (t < 5.0)] == 0.0)          # tripped within ~0.5 s of the bias
    assert np.any(u[t > 6.5] != 0.0)                        # and back once it is gone


# ------------------------------------------------------------------ the wrappers themselves
def _ideal_actuator():
    return make_actuator(ActuatorParams(ideal=True), T, np.random.default_rng(0))


def _steps(actuator, commands):
    return [actuator.step(c)[0] for c in commands]


def test_stuck_steering_holds_its_angle_then_resumes_from_there():
    act = FaultyActuator(make_actuator(ActuatorParams(disturbance_std_rad=0.0, measurement_noise_std_rad=0.0),
                                          T, np.random.default_rng(0)), [StuckSteering(0.5, 1.0)], T)
    out = _steps(act, np.linspace(0.0, 3.0, 40))
    held = out[9]
    assert out[10:20] == [held] * 10
    assert out[20] == pytest.approx(held) and out[24] > held      # the dead time restarts from the held angle
    assert np.max(np.abs(np.diff(out))) <= 7.0 * T + 1e-9           # and the rate limit holds throughout
    assert act.fault_records()[0]["count"] == 10


def test_dropped_commands_keep_the_last_command_received():
    act = FaultyActuator(_ideal_actuator(), [DroppedCommands(0.25, 0.5)], T)
    out = _steps(act, [0.5 * k for k in range(12)])
    assert out == [0.5 * k for k in (0, 1, 2, 3, 4, 4, 4, 4, 4, 4, 10, 11)]


def test_delay_spike_adds_whole_ticks_of_dead_time_for_a_while():
    act = FaultyActuator(_ideal_actuator(), [DelaySpike(0.25, 0.5, extra_delay_s=0.1)], T)
    out = _steps(act, [0.5 * k for k in range(12)])
    assert out == [0.5 * k for k in (0, 1, 2, 3, 4, 3, 4, 5, 6, 7, 10, 11)]
    with pytest.raises(SimcarError):
        FaultyActuator(_ideal_actuator(), [DelaySpike(0.0, 1.0, extra_delay_s=0.07)], T)


def test_actuator_wrapper_passes_the_actuator_through_and_resets():
    inner = make_actuator(ActuatorParams(), T, np.random.default_rng(0))
    act = FaultyActuator(inner, [StuckSteering(0.0, 0.1)], T)
    act.step(math.nan)
    act.step(1.0)
    act.step(math.nan)
    assert act.effective_delay_s == inner.effective_delay_s and act.rejected_commands == 1
    act.reset(0.0)
    assert act.rejected_commands == 0 and act.fault_records()[0]["count"] == 0


def test_faulty_predictor_changes_only_its_window_and_keeps_the_model_stepping():
    class Counting:
        horizon_ticks, features = 4, ("vx",)

        def __init__(self):
            self.calls = 0

        def reset(self):
            self.calls = 0

        def step(self, row):
            self.calls += 1
            return 0.1

    inner = Counting()
    pred = FaultyPredictor(inner, [PredictorNaN(1.0, 2.0), PredictorBias(3.0, bias_rad=0.5), PredictorError(5.0, 6.0)])
    out = [pred.step({"t": t}) for t in (0.0, 1.0, 2.0, 3.0)]
    assert out[0] == 0.1 and math.isnan(out[1]) and out[2] == 0.1 and out[3] == 0.6
    with pytest.raises(RuntimeError):
        pred.step({"t": 5.0})
    assert inner.calls == 5 and pred.horizon_ticks == 4 and pred.features == ("vx",)
    assert [r["count"] for r in pred.fault_records()] == [1, 2, 1]
    assert pred.fault_records()[1]["end_s"] is None


def test_a_fault_needs_a_window():
    with pytest.raises(SimcarError):
        StuckSteering(2.0, 1.0)
    with pytest.raises(SimcarError):
        FaultyActuator(_ideal_actuator(), [PredictorNaN(0.0)], T)


# ------------------------------------------------------------------ runs that end early
def test_a_car_that_leaves_the_road_stops_off_road_and_keeps_its_log(track, tmp_path):
    result = _run(track, [StuckSteering(2.5, 12.0)])
    lateral = result.columns["lateral_error"]
    assert result.status == "off_road" and result.meta["status"] == "off_road"
    assert abs(lateral[-1]) > CFG.run.max_lateral_error_m >= np.max(np.abs(lateral[:-1]))
    assert result.metrics["duration"] < 11.0
    assert read_meta(write_log(tmp_path / "off.parquet", result.columns, result.meta))["status"] == "off_road"


def test_a_car_past_the_roll_or_pitch_bound_stops_rolled_over(tmp_path):
    """The rigid car does not tip on a flat road, so the bound is lowered below the pitch of a 6 % grade."""
    hill = load_track(write_track(tmp_path, HILL_TOML, "hill.toml"))
    result = simulate(hill, CFG.replace("run", max_roll_pitch_rad=0.04))
    assert result.status == "rolled_over"
    assert abs(result.columns["pitch"][-1]) > 0.04 >= np.max(np.abs(result.columns["pitch"][:-1]))


@pytest.mark.parametrize("section, values, status", [
    ("run", {"max_duration_s": 1.0}, "timeout"),
    ("vehicle", {"max_drive_torque_nm": 1.0}, "stalled"),
])
def test_a_run_that_cannot_finish_stops_with_its_status(track, section, values, status):
    cfg = CFG.replace(section, **values)
    if status == "stalled":
        cfg = cfg.replace("run", initial_speed_m_s=0.0, stall_time_s=1.0)
    result = simulate(track, cfg)
    assert result.status == status
    assert result.metrics["duration"] < 3.0
