"""The learned actuator residual: the identified model's h-step prediction is timed right, the
derived target is its error, the pipeline takes it off the rolled-forward wheel angle at its gain,
and the MPC loads a residual model only for the dead time it is told."""
import json

import math

import numpy as np
import pytest

from simcar.cli import main
from simcar.config import SimConfig
from simcar.control.authority import AccuracyGuard
from simcar.control.lateral_model import DELTA, ActuatorModel, CarModel, LateralModel, Pipeline
from simcar.control.mpc import MpcTracker
from simcar.errors import SimcarError
from simcar.learn.actuator_id import identify
from simcar.learn.actuator_residual import linear_prediction, residual_logs
from simcar.logs import Log
from simcar.plant.tracks import load_track


def _fit(a=0.0, b=1.0, d=2, f=0.0):
    return {"a": a, "b": b, "dead_time_ticks": d, "remainder_ticks": f}


def test_a_pure_dead_time_is_predicted_exactly_up_to_its_horizon():
    rng = np.random.default_rng(0)
    u = rng.normal(size=300)
    d = 2
    y = np.concatenate([np.full(d + 1, u[0]), u[:-(d + 1)]])   # y(k) = u(k - 1 - d): the ideal actuator, d late
    for h in range(1, d + 2):
        pred = linear_prediction(u, y, _fit(d=d), h)
        np.testing.assert_allclose(pred[h + d + 1:], y[h + d + 1:], atol=1e-12)
    with pytest.raises(SimcarError):
        linear_prediction(u, y, _fit(d=d), d + 2)   # needs commands not sent yet


def test_a_lag_is_predicted_as_the_model_runs_it():
    rng = np.random.default_rng(1)
    u = rng.normal(size=200)
    fit = _fit(a=0.6, b=0.4, d=1)
    y = np.zeros(200)
    for k in range(1, 200):
        y[k] = 0.6 * y[k - 1] + 0.4 * (u[k - 2] if k >= 2 else u[0])
    np.testing.assert_allclose(linear_prediction(u, y, fit, 2)[4:], y[4:], atol=1e-12)
    np.testing.assert_allclose(identify([Log({"t": np.arange(200) * 0.05, "steering_wheel_angle_cmd": u,
                                              "steering_wheel_angle": y}, {"control_period_s": 0.05})])["fit"]["a"],
                               0.6, atol=1e-6)


def test_residual_logs_make_the_trainers_target_the_linear_models_error():
    rng = np.random.default_rng(2)
    n = 100
    cols = {"t": np.arange(n) * 0.05, "steering_wheel_angle_cmd": rng.normal(size=n),
            "steering_wheel_angle": rng.normal(size=n), "steering_wheel_angle_cmd_nominal": np.zeros(n),
            "compensation": np.ones(n)}
    fit = _fit(a=0.5, b=0.5, d=1)
    (derived,) = residual_logs([Log(cols, {"control_period_s": 0.05})], fit, 2)
    pred = linear_prediction(cols["steering_wheel_angle_cmd"], cols["steering_wheel_angle"], fit, 2)
    np.testing.assert_allclose(derived["steering_wheel_angle_cmd_nominal"] - derived["steering_wheel_angle"],
                               pred - cols["steering_wheel_angle"])
    assert not derived["compensation"].any()


def test_train_residual_of_and_the_mpc_that_uses_it(tiny_collection, tmp_path, capsys):
    act = tmp_path / "actuator.json"
    assert main(["identify", str(tiny_collection), "--out", str(act)]) == 0
    model = tmp_path / "residual"
    assert main(["train", str(tiny_collection), "--residual-of", str(act), "--out", str(model),
                 "--ensemble", "2", "--epochs", "3"]) == 0
    out = capsys.readouterr().out
    assert "identified model's RMSE on the test runs" in out
    meta = json.loads((model / "model.json").read_text())
    fit = json.loads(act.read_text())["fit"]
    ticks = round(fit["dead_time_ticks"] + fit["remainder_ticks"])
    assert meta["horizon_ticks"] == max(1, ticks) and "identified actuator model's error" in meta["training"]["target"]
    told = SimConfig().replace("mpc", actuator_dead_time_s=ticks * 0.05, actuator_residual_model=str(model))
    assert MpcTracker(load_track("dlc"), told).pipeline.residual is not None
    wrong = told.replace("mpc", actuator_dead_time_s=(ticks + 1) * 0.05)
    with pytest.raises(SimcarError, match="predicts"):
        MpcTracker(load_track("dlc"), wrong)
    assert main(["train", str(tiny_collection), "--residual-of", str(tmp_path / "nope.json"),
                 "--out", str(tmp_path / "x")]) == 2


class _ConstantResidual:
    """A stand-in for a learned residual: predicts `value` rad, `horizon_ticks` ahead."""

    def __init__(self, value, horizon_ticks):
        self.value, self.horizon_ticks = value, horizon_ticks

    def step(self, obs):
        return self.value

    def reset(self):
        pass


def test_the_pipeline_takes_the_residual_off_the_rolled_forward_angle_at_its_gain():
    car = CarModel.from_config(SimConfig())
    model = LateralModel(car, ActuatorModel(2, 0.1, 0.97), 0.05)
    model.discretise(8.0)
    obs = {"wz": 0.05, "lateral_error": 0.1, "heading_error": -0.02, "vy": 0.01, "steering_wheel_angle": 0.3}
    states = {}
    for gain in (0.0, 0.5, 1.0):
        pipe = Pipeline(model, _ConstantResidual(0.04, 2), gain)
        pipe.push(0.35)
        pipe.push(0.4)
        states[gain] = pipe.state_after(obs, [0.01, 0.01])
    plain = Pipeline(model)
    plain.push(0.35)
    plain.push(0.4)
    np.testing.assert_allclose(states[0.0], plain.state_after(obs, [0.01, 0.01]), atol=1e-15)
    for gain in (0.5, 1.0):   # all of gain x residual off the wheel angle at the pipeline's end
        assert states[gain][DELTA] == pytest.approx(states[0.0][DELTA] - gain * 0.04 / car.steering_ratio, abs=1e-12)
    assert states[1.0][0] != states[0.0][0]   # and it acted along the rollout, on the lateral error too
    with pytest.raises(ValueError, match="3 ticks ahead"):
        Pipeline(model, _ConstantResidual(0.04, 3))
    with pytest.raises(ValueError, match="pass both"):   # an accuracy guard alone would be ignored
        Pipeline(model, _ConstantResidual(0.04, 2), 1.0, None, AccuracyGuard(2, 2.0, 0.3, 0.05))


@pytest.mark.parametrize("spread_rad, share", [(0.001, 1.0), (0.02, 0.5), (0.05, 0.0)])
def test_the_guard_takes_off_the_share_of_the_residual_its_members_spread_allows(spread_rad, share):
    """Authority full below 0.01 rad of spread, none above 0.03: once the lag has settled the
    correction is that share of the unguarded one; the lag starts from full authority."""
    from simcar.control.authority import Authority
    car = CarModel.from_config(SimConfig())
    model = LateralModel(car, ActuatorModel(2, 0.1, 0.97), 0.05)
    model.discretise(8.0)
    obs = {"wz": 0.05, "lateral_error": 0.1, "heading_error": -0.02, "vy": 0.01, "steering_wheel_angle": 0.3}
    residual = _ConstantResidual(0.04, 2)
    residual.last_spread_rad = spread_rad
    guard = Authority(0.01, 0.03, 0.0, 0.25, 0.05)
    guarded, plain = Pipeline(model, residual, 1.0, guard), Pipeline(model)
    for pipe in (guarded, plain):
        pipe.push(0.35)
        pipe.push(0.4)
    first = guarded.state_after(obs, [0.01, 0.01])
    assert guard.factor == pytest.approx(1.0 - (1.0 - share) * (1.0 - math.exp(-0.05 / 0.25)))
    for _ in range(200):
        z = guarded.state_after(obs, [0.01, 0.01])
    unguarded = 0.04 / car.steering_ratio
    assert plain.state_after(obs, [0.01, 0.01])[DELTA] - z[DELTA] == pytest.approx(share * unguarded, abs=1e-9)
    assert first[DELTA] <= z[DELTA] + 1e-15   # the factor only fell: the first tick took off the most
    guarded.reset()
    assert guard.factor == 1.0


def test_a_residual_without_a_validation_spread_is_refused_while_the_guard_is_on(tmp_path):
    from simcar.control.mpc import residual_guards

    class Old:
        horizon_ticks = 2

        class artifact:
            metrics = {"test": {}}
    with pytest.raises(SimcarError, match="residual_spread_zero_factor = 0"):
        residual_guards(Old(), SimConfig(), "old_model")
    assert residual_guards(Old(), SimConfig().replace("mpc", residual_spread_zero_factor=0.0, residual_accuracy_time_constant_s=0.0), "old_model") == (None, None)



def test_the_accuracy_guard_scores_each_prediction_on_the_value_measured_its_horizon_later():
    """A residual that knows the truth earns full authority, one that doubles the model's error none;
    the prediction of tick k is scored at tick k + h, not before."""
    from simcar.control.authority import AccuracyGuard
    truth = [math.sin(0.3 * k) for k in range(60)]
    for learned_share, expected in ((1.0, 1.0), (0.0, 0.0), (-1.0, 0.0), (0.5, 1.0), (0.03, 0.6)):
        guard = AccuracyGuard(horizon_ticks=2, time_constant_s=1.0, margin=0.1, period_s=0.05)
        for k in range(58):
            guard.observe(truth[k])
            if k < 2:
                assert guard.target() == 1.0 and guard.mse_model == 0.0   # nothing scored yet
            model_error = 0.1 * math.cos(0.7 * k)
            # the model predicts truth[k + 2] + model_error; the learned error is a share of that error
            guard.record(truth[k + 2] + model_error, learned_share * model_error)
        assert guard.target() == pytest.approx(expected, abs=0.02), learned_share


def test_the_gain_rules_stored_residual_gain_applies_to_the_committed_residual_only(tmp_path):
    """compare runs the committed residual at the rule's stored gain (matched by its weights' SHA-256, so a
    copy elsewhere is the same model); another residual (a study's, a user's --residual-model, here the
    committed one with one weight changed) at `[mpc] actuator_residual_gain`, since the rule never scored it."""
    from simcar.experiments.contenders import ComparisonSpec, reference_configs, run_config
    from simcar.experiments.tuning import stored_residual_gain
    from tiny import copy_and_altered
    from simcar.resources import residual_model_dir
    cfg = SimConfig().replace("mpc", actuator_residual_gain=0.3).replace("sensors", preset="ideal")   # the rule's world
    stored = stored_residual_gain(reference_configs(cfg)[1], "mpc", residual_model_dir())
    assert stored is not None and stored != 0.3

    def gain_of(model_dir):
        return run_config("mpc_learned_actuator", cfg, ComparisonSpec("", residual_model_dir=str(model_dir))
                          ).mpc.actuator_residual_gain
    copy_dir, other_dir = copy_and_altered(residual_model_dir(), tmp_path)
    assert gain_of(residual_model_dir()) == stored and gain_of(copy_dir) == stored
    assert gain_of(other_dir) == 0.3
    other = run_config("mpc_learned_actuator", cfg, ComparisonSpec("", residual_model_dir=str(other_dir)))
    assert other.mpc.actuator_residual_model == str(other_dir)
