"""`simcar identify` on plants whose actuator is known: the dead time exactly, the lag within 20 %."""
import json

import pytest

from simcar.cli import main
from simcar.config import SimConfig
from simcar.learn.actuator_id import identify
from simcar.logs import write_log, read_log
from simcar.plant.tracks import load_track
from simcar.sim import simulate


def _logs(tmp_path, **actuator):
    cfg = SimConfig().replace("actuator", model="dead_time", disturbance_std_rad=0.0, **actuator).replace(
        "sensors", preset="ideal")   # exact steering sensor: the fit's own resolution, no centre offset
    paths = []
    for i, track in enumerate(("rfs_esses", "dlc")):
        r = simulate(load_track(track), cfg.replace("run", seed=i))
        paths.append(tmp_path / f"{track}.parquet")
        write_log(paths[-1], r.columns, r.meta)
    return paths


@pytest.mark.parametrize("dead_time_s, lag_s", [(0.2, 0.1), (0.1, 0.05), (0.15, 0.0)])
def test_identify_finds_the_dead_time_exactly_and_the_lag_within_20_percent(tmp_path, dead_time_s, lag_s):
    fit = identify([read_log(p) for p in _logs(tmp_path, dead_time_s=dead_time_s, lag_tau_s=lag_s)])["fit"]
    assert fit["dead_time_ticks"] + fit["remainder_ticks"] == round(dead_time_s / 0.05)
    assert fit["lag_tau_s"] == pytest.approx(lag_s, rel=0.2, abs=0.01)
    assert fit["gain"] == pytest.approx(1.0, abs=0.03)


def test_identify_cli_writes_actuator_json_and_beats_the_pure_delay(tmp_path, capsys):
    paths = _logs(tmp_path, dead_time_s=0.1, lag_tau_s=0.15)
    out = tmp_path / "actuator.json"
    assert main(["identify", *map(str, paths), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "pure delay" in text and "actuator_dead_time_s = 0.1" in text
    data = json.loads(out.read_text())
    assert data["fit"]["rmse_rad"] < data["pure_delay"]["rmse_rad"]
    assert main(["identify", *map(str, paths), "--out", str(out)]) == 2   # exists: --force needed


def test_resampled_fits_are_deterministic_and_spread_around_the_full_fit(tmp_path):
    """A bootstrap over runs: the same seed gives the same fits, another seed other draws; the fits of
    an exactly known actuator stay near it, and the CLI reports their spread."""
    from simcar.learn.actuator_id import resampled, resampled_spread
    paths = _logs(tmp_path, dead_time_s=0.1, lag_tau_s=0.15)
    logs = [read_log(p) for p in paths]
    first, again, other = resampled(logs, 4, seed=1), resampled(logs, 4, seed=1), resampled(logs, 4, seed=2)
    gains = [f["fit"]["gain"] for f in first]
    assert gains == [f["fit"]["gain"] for f in again]
    assert gains != [f["fit"]["gain"] for f in other]
    spread = resampled_spread(first)
    assert spread["gain"]["mean"] == pytest.approx(1.0, abs=0.03)
    assert spread["lag_tau_s"]["mean"] == pytest.approx(0.15, rel=0.2)
    out = tmp_path / "actuator.json"
    assert main(["identify", *map(str, paths), "--out", str(out), "--resamples", "3"]) == 0
    data = json.loads(out.read_text())
    assert len(data["resampled"]) == 3 and data["resampled_spread"]["gain"]["std"] >= 0.0


def test_the_controllers_car_is_the_identified_one_not_the_plants():
    from simcar.config import SimConfig
    from simcar.control.lateral_model import CarModel
    cfg = SimConfig()
    softer = cfg.replace("vehicle", cornering_stiffness_front_n_rad=0.8e5, cornering_stiffness_rear_n_rad=0.9e5)
    assert CarModel.from_config(softer) == CarModel.from_config(cfg)   # the plant changed, the model did not
    told = cfg.replace("mpc", model_cornering_stiffness_rear_n_rad=0.9e5)
    assert CarModel.from_config(told).cr_n_rad == 0.9e5                 # until it is told again


def test_the_car_fit_follows_the_plants_rear_tyres():
    import dataclasses

    from simcar.config import SimConfig
    from simcar.learn.car_id import identify_car
    from simcar.logs import Log
    from simcar.plant.tracks import load_track
    from simcar.sim import simulate

    def fit(cfg):
        logs = []
        for seed in (0, 1):
            run = simulate(load_track("rfs_esses"), dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, seed=seed)))
            logs.append(Log(run.columns, run.meta))
        m = cfg.mpc
        return identify_car(logs, m.model_mass_kg, m.yaw_inertia_kg_m2, cfg.vehicle.wheelbase_m - m.cg_to_rear_axle_m,
                            m.cg_to_rear_axle_m, cfg.vehicle.steering_ratio)

    nominal = fit(SimConfig())
    soft_rear = fit(SimConfig().replace("vehicle", cornering_stiffness_rear_n_rad=0.7 * 1.4e5))
    assert nominal["lateral_force_r2"] > 0.8
    ratio = soft_rear["cornering_stiffness_rear_n_rad"] / nominal["cornering_stiffness_rear_n_rad"]
    assert 0.6 < ratio < 0.85
    assert abs(soft_rear["cornering_stiffness_front_n_rad"] / nominal["cornering_stiffness_front_n_rad"] - 1) < 0.15
