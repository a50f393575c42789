"""Table I PCA, Fig 6 RMSE and Fig 7 delay sweep on synthetic logs with a known delay."""
import json

import numpy as np
import pytest

from simcar.learn.analysis import delay_analysis, delay_sweep, feature_ranking, pca_table, steering_rmse
from simcar.cli import main
from simcar.logs import Log
from simcar.learn.nn.synthetic import synth_columns, synth_logs, synth_meta, write_synth_logs


def _log(cols, period=0.05):
    return Log(cols, {"control_period_s": period}, None)


def test_delay_sweep_finds_a_pure_dead_time():
    t = np.arange(600) * 0.05
    cmd = np.sin(0.8 * t) + 0.5 * np.sin(2.1 * t)
    meas = np.interp(t - 0.16, t, cmd)
    cols = {"t": t, "steering_wheel_angle_cmd": cmd, "steering_wheel_angle": meas}
    sweep = delay_sweep([_log(cols)])
    assert np.argmin(sweep) == 8 and sweep[8] == pytest.approx(0.0, abs=1e-12)
    assert sweep[0] > 0.1


def test_delay_analysis_on_synthetic_dead_time_and_lag():
    logs = synth_logs(n_logs=3, n_rows=900, delay_ticks=4)
    d = delay_analysis(logs)
    assert abs(d["tau_hat"] - d["actuator_delay_s"]) <= 0.02 + 1e-9   # 0.2 s dead time + 0.03 s lag
    assert 0.5 < d["delay_share"] < 1.0
    assert d["delay_share"] == pytest.approx(1 - d["rmse_at_tau_hat"] / d["rmse_at_zero"])
    assert len(d["sweep_rmse"]) == 21 and d["shifts_s"][-1] == pytest.approx(0.40)


def test_straight_and_curve_rmse_split_on_command_magnitude():
    cmd = np.array([0.0, 0.1, -0.2, 0.5, -1.0, 2.0])
    meas = cmd - np.array([0.1, -0.1, 0.1, 0.3, -0.3, 0.3])
    r = steering_rmse([_log({"t": np.arange(6) * 0.05, "steering_wheel_angle_cmd": cmd,
                             "steering_wheel_angle": meas})])
    assert r["n_straight"] == 3 and r["n_curve"] == 3
    assert r["rmse_straight"] == pytest.approx(0.1)
    assert r["rmse_curve"] == pytest.approx(0.3)
    assert r["rmse_total"] == pytest.approx(np.sqrt((3 * 0.01 + 3 * 0.09) / 6))


def test_pca_matches_numpy_covariance_eigenvalues():
    logs = synth_logs(n_logs=2, n_rows=400)
    raw, std = pca_table(logs), pca_table(logs, standardise=True)
    from simcar.learn.analysis import PCA_FEATURES
    x = np.concatenate([np.stack([lg.columns[f] for f in PCA_FEATURES], 1) for lg in logs])
    expected = np.sort(np.linalg.eigvalsh(np.cov(x.T)))[::-1]
    got = np.array([r["eigenvalue"] for r in raw["rows"]])
    assert np.allclose(got, np.clip(expected, 0, None), rtol=1e-6, atol=1e-9)
    assert sum(r["cr"] for r in raw["rows"]) == pytest.approx(1.0)
    assert len({r["feature"] for r in raw["rows"]}) == len(PCA_FEATURES)   # each feature named once
    assert raw["selected"][0] == "turning_radius"      # units decide the raw ranking
    assert sum(r["eigenvalue"] for r in std["rows"]) <= len(PCA_FEATURES) + 1e-9


def test_ranking_puts_command_history_above_speed():
    logs = synth_logs(n_logs=2, n_rows=600)
    rank = feature_ranking(logs, horizon=4)
    r2 = {r["feature"]: r["tap_r2"] for r in rank["rows"]}
    assert r2["steering_wheel_angle_cmd_nominal"] > 0.9 > r2["vx"]
    assert rank["preset_tap_r2"]["default"] > rank["preset_tap_r2"]["paper"]


def test_analyze_cli_writes_outputs_and_json(tmp_path, capsys):
    write_synth_logs(tmp_path / "logs", n_logs=2, n_rows=900)
    out = tmp_path / "an"
    assert main(["analyze", str(tmp_path / "logs"), "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("tau_hat", "delay_share", "rmse_straight", "rmse_curve", "rmse_total"):
        assert isinstance(d[key], float)
    for name in ("fig6_steering.png", "fig7_delay.png", "summary.md", "analysis.json"):
        assert (out / name).stat().st_size > 0
    full = json.loads((out / "analysis.json").read_text())
    assert full["delay"]["tau_hat"] == d["tau_hat"] and "71.3 %" in (out / "summary.md").read_text()


def test_analyze_refuses_nan_and_missing_columns(tmp_path, capsys):
    cols = synth_columns(300)
    cols["vx"][10] = np.nan
    from simcar.logs import write_log
    write_log(tmp_path / "nan.parquet", cols, synth_meta())
    assert main(["analyze", str(tmp_path / "nan.parquet"), "--out", str(tmp_path / "o")]) == 2
    assert "NaN" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    import pyarrow.parquet as pq
    table = pq.read_table(tmp_path / "nan.parquet").drop(["steering_wheel_torque"])
    pq.write_table(table, tmp_path / "missing.parquet")
    assert main(["analyze", str(tmp_path / "missing.parquet")]) == 2
    assert "steering_wheel_torque" in capsys.readouterr().err
