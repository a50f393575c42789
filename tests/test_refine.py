"""`simcar refine`: N closed-loop iterations on a tiny collection; the target of a compensated log."""
import json

import numpy as np
import pytest

from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.experiments.collect import collect
from simcar.experiments.refine import refine, road_score
from simcar.learn.nn.data import actuator_delay_ticks, target_error
from simcar.logs import read_log


def test_refine_runs_n_iterations_adding_compensated_logs(tmp_path):
    cfg = SimConfig().replace("compensator", prediction_deadband_rad=0.0)   # the tiny model's u must not vanish
    collect(tmp_path / "c", ["rfs_straight"], 5, cfg, progress=False, test_runs_per_track=1)
    out = tmp_path / "r"
    result = refine([tmp_path / "c"], out, 2, cfg, runs=1, ensemble=2, epochs=3, tracks=("rfs_straight",),
                    early_stop=False)
    rows = result["iterations"]
    assert [r["iteration"] for r in rows] == [0, 1, 2]
    assert [r["logs"] for r in rows] == [6, 7, 8]       # one closed-loop log added per iteration
    assert (out / "model" / "model.json").exists() and (out / "iterations.png").exists()
    # accepted: a better training-road score and no training-road run > 5 % worse than with the first model
    assert rows[0]["accepted"] and rows[0]["worst_run_change_percent"] == 0.0
    best = rows[0]["training_road_score"]
    for r in rows[1:]:
        assert r["accepted"] == (r["training_road_score"] < best and r["worst_run_change_percent"] <= 5.0)
        best = r["training_road_score"] if r["accepted"] else best
    assert json.loads((out / "iterations.json").read_text())["kept_iteration"] == \
        max(r["iteration"] for r in rows if r["accepted"])
    log = read_log(next((out / "iter_0" / "closed_loop").glob("*.parquet")))
    u = log.columns["compensation"]
    assert np.any(u != 0.0)
    d = actuator_delay_ticks(log, 99)
    assert d == round(cfg.actuator.dead_time_s / cfg.control.control_period_s) == 3
    expected = log.columns["steering_wheel_angle_cmd_nominal"] - log.columns["steering_wheel_angle"]
    expected[d:] += u[:-d]
    np.testing.assert_allclose(target_error(log, 99), expected)


def test_refine_keeps_no_model_when_no_iteration_is_accepted(tmp_path, monkeypatch):
    """With a bound no run can meet, every iteration is refused: no OUT/model (a stale one from an
    earlier run is removed), kept_iteration None, and the loop went on past iteration 0 only."""
    import simcar.experiments.refine as refine_module
    monkeypatch.setattr(refine_module, "NO_WORSE_THAN_PERCENT", -1e9)
    cfg = SimConfig().replace("compensator", prediction_deadband_rad=0.0)
    collect(tmp_path / "c", ["rfs_straight"], 5, cfg, progress=False, test_runs_per_track=1)
    out = tmp_path / "r"
    (out / "model").mkdir(parents=True)
    (out / "model" / "model.json").write_text("{}")
    result = refine([tmp_path / "c"], out, 3, cfg, runs=1, ensemble=2, epochs=3, tracks=("rfs_straight",))
    assert [r["accepted"] for r in result["iterations"]] == [False, False]   # stopped at the first refusal after 0
    assert result["kept_iteration"] is None and not (out / "model").exists()
    assert json.loads((out / "iterations.json").read_text())["kept_iteration"] is None


def test_refine_refuses_evaluation_tracks_and_collections_without_test_runs(tmp_path):
    with pytest.raises(SimcarError, match="evaluation track"):
        refine([tmp_path], tmp_path / "r", 1, SimConfig(), tracks=("dlc",))
    with pytest.raises(SimcarError, match="iterations"):
        refine([tmp_path], tmp_path / "r", 0, SimConfig())


def test_road_score_is_two_without_change_and_infinite_when_a_run_fails():
    base = [{"max_abs_lateral_error": 0.2, "steering_oscillation": 1.0, "status": "completed"}]
    assert road_score(base, base) == 2.0
    assert road_score([dict(base[0], status="off_road")], base) == np.inf


def test_refine_residual_drives_the_mpc_with_the_residual_acting_and_trains_on_those_runs(tmp_path):
    from simcar.experiments.refine import LearnedResidual, closed_loop_run, mpc_told
    from simcar.learn.nn.artifact import load_artifact
    from simcar.resources import residual_model_dir
    identified = {"fit": load_artifact(residual_model_dir()).training["actuator_fit"], "period_s": 0.05}
    mpc = mpc_told(SimConfig(), identified)
    collect(tmp_path / "c", ["rfs_straight"], 3, mpc, progress=False, test_runs_per_track=1)
    out = tmp_path / "r"
    result = refine([tmp_path / "c"], out, 1, SimConfig(), runs=1, ensemble=2, epochs=3, tracks=("rfs_straight",),
                    early_stop=False, residual_of=identified)
    rows = result["iterations"]
    assert [r["logs"] for r in rows] == [4, 5] and result["learned"] == "mpc_actuator_residual"
    model = load_artifact(out / "iter_1" / "model")
    assert model.training["actuator_fit"] == identified["fit"] and model.horizon_ticks == 2
    assert model.training["n_train"] > load_artifact(out / "iter_0" / "model").training["n_train"]
    # the closed-loop log was driven by the MPC with iteration 0's residual acting: not the MPC's own commands
    log = read_log(next((out / "iter_0" / "closed_loop").glob("*.parquet")))
    spec_log = tmp_path / "plain"
    from simcar.experiments.collect import plan_runs
    spec = plan_runs(["rfs_straight"], 1, 0, 0)[0]
    closed_loop_run(spec, mpc, None, str(spec_log), LearnedResidual(identified))
    plain = read_log(spec_log / spec.file_name)
    n = min(len(log), len(plain))
    assert not np.array_equal(log.columns["steering_wheel_angle_cmd"][:n], plain.columns["steering_wheel_angle_cmd"][:n])


def test_refine_residual_refuses_an_actuator_without_a_whole_tick_of_dead_time(tmp_path):
    fit = {"dead_time_ticks": 0, "remainder_ticks": 0.25, "lag_tau_s": 0.1, "gain": 1.0}
    with pytest.raises(SimcarError, match="no whole tick"):
        refine([tmp_path], tmp_path / "r", 1, SimConfig(), residual_of={"fit": fit, "period_s": 0.05})
