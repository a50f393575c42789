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
    assert rows[0]["accepted"] and rows[0]["worst_run_change_vs_first_percent"] == 0.0
    best = rows[0]["training_road_score"]
    for r in rows[1:]:
        assert r["accepted"] == (r["training_road_score"] < best and r["worst_run_change_vs_first_percent"] <= 5.0)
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


def test_refine_refuses_evaluation_tracks_and_collections_without_test_runs(tmp_path):
    with pytest.raises(SimcarError, match="evaluation track"):
        refine([tmp_path], tmp_path / "r", 1, SimConfig(), tracks=("dlc",))
    with pytest.raises(SimcarError, match="iterations"):
        refine([tmp_path], tmp_path / "r", 0, SimConfig())


def test_road_score_is_two_without_change_and_infinite_when_a_run_fails():
    base = [{"max_abs_lateral_error": 0.2, "steering_oscillation": 1.0, "status": "completed"}]
    assert road_score(base, base) == 2.0
    assert road_score([dict(base[0], status="off_road")], base) == np.inf
