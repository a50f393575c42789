"""Cars and roads that vary (simcar.plant.world): the draws, what each does to the plant, and compare over plants."""
import json
import math

import numpy as np
import pytest

from simcar.cli import main
from simcar.config import SimConfig, WORLD_PRESETS
from simcar.constants import GRAVITY_M_S2
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.tracks import load_track
from simcar.plant.world import PRESETS, PlantDraw, Wind, draw_plant


def test_a_draw_is_its_index_and_seed_and_lies_in_its_preset_ranges():
    world = SimConfig().replace("world", preset="everyday", plant=3, seed=7).world
    draw = draw_plant(world)
    assert draw == draw_plant(world) and draw.index == 3 and not draw.is_nominal
    assert draw != draw_plant(SimConfig().replace("world", preset="everyday", plant=4, seed=7).world)
    assert draw != draw_plant(SimConfig().replace("world", preset="everyday", plant=3, seed=8).world)
    for preset in WORLD_PRESETS:
        for plant in range(8):
            d = draw_plant(SimConfig().replace("world", preset=preset, plant=plant).world).to_dict()
            for name, (lo, hi) in PRESETS[preset].items():
                assert lo <= d[name] <= hi, (preset, name)
    assert draw_plant(SimConfig().world).is_nominal


def test_a_varied_plant_changes_the_plant_and_not_what_the_controllers_are_told():
    cfg = SimConfig()
    draw = draw_plant(cfg.replace("world", preset="adverse").world)
    plant_cfg = draw.plant_config(cfg)
    assert plant_cfg.vehicle.cornering_stiffness_front_n_rad == pytest.approx(
        cfg.vehicle.cornering_stiffness_front_n_rad * draw.cornering_scale_front)
    assert plant_cfg.actuator.eps_coulomb_friction_nm != cfg.actuator.eps_coulomb_friction_nm
    assert plant_cfg.mpc == cfg.mpc   # the controllers' car ([mpc]) is the told one
    from simcar.control.lateral_model import CarModel
    varied = cfg.replace("world", preset="adverse", plant=5)
    assert CarModel.from_config(varied) == CarModel.from_config(cfg)


def test_a_payload_is_a_real_mass_behind_the_centre_of_mass():
    track = load_track("rfs_straight")
    cfg = SimConfig().replace("run", initial_speed_m_s=0.0)

    def settled_loads(draw_cfg):
        with PyBulletPlant(track, draw_cfg, 0.0) as plant:
            plant.apply_drive(0.0, 1.0, 0.0)
            for _ in range(40):   # 2 s at rest, brakes on
                plant.step()
            return list(plant.vehicle.normal_loads_n)

    empty = settled_loads(cfg)
    # a varied world whose only change is the payload: 300 kg 1 m behind the centre of mass
    import simcar.plant.pybullet_plant as pp
    original = pp.draw_plant
    pp.draw_plant = lambda world: PlantDraw(preset="everyday", payload_kg=300.0, payload_ahead_of_com_m=-1.0)
    try:
        loaded = settled_loads(cfg)
    finally:
        pp.draw_plant = original
    assert sum(loaded) - sum(empty) == pytest.approx(300.0 * GRAVITY_M_S2, rel=0.03)
    rear_share = lambda loads: (loads[2] + loads[3]) / sum(loads)
    assert rear_share(loaded) > rear_share(empty) + 0.03


def test_the_wind_pushes_the_car_the_way_the_air_goes_and_more_with_speed():
    still = PlantDraw(wind_mean_m_s=10.0, gust_intensity=0.0, wind_from_rad=math.pi / 2)   # from +y, towards -y
    wind = Wind(still, 0, 0, 0.05)
    at_rest = wind.side_force_n((0.0, 0.0), 0.0)   # the car faces +x: the air goes to its right
    assert at_rest < 0.0
    assert abs(wind.side_force_n((20.0, 0.0), 0.0)) > 2.0 * abs(at_rest)
    assert wind.side_force_n((0.0, 0.0), math.pi) > 0.0   # facing -x, the same air goes to its left
    gusty = Wind(PlantDraw(wind_mean_m_s=10.0, gust_intensity=0.2), 0, 0, 0.05)
    gusts = []
    for _ in range(4000):
        gusty.advance()
        gusts.append(gusty.gust_m_s)
    assert np.std(gusts) == pytest.approx(2.0, rel=0.25)


def test_the_road_turns_wet_where_the_config_says_under_each_wheel():
    track = load_track("rfs_straight")
    cfg = SimConfig().replace("world", wet_from_m=5.0, wet_friction=0.5)
    with PyBulletPlant(track, cfg, 10.0) as plant:
        plant.step()
        assert plant.vehicle.gear.friction == [1.0] * 4    # the front axle at ~2.9 m
        for _ in range(6):   # 0.3 s at 10 m/s: the front axle is past 5 m, the rear not yet
            plant.step()
        assert plant.vehicle.gear.friction == [0.5, 0.5, 1.0, 1.0]
        for _ in range(6):
            plant.step()
        assert plant.vehicle.gear.friction == [0.5] * 4


def test_a_varied_world_needs_the_raycast_car(tmp_path, capsys):
    config = tmp_path / "rigid.toml"
    config.write_text('[world]\npreset = "everyday"\n[vehicle]\nsuspension = "rigid"\n')
    assert main(["drive", "--track", "rfs_straight", "--config", str(config)]) == 2
    assert "raycast" in capsys.readouterr().err


def test_compare_over_plants_gives_median_p90_worst_and_each_draw(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--track", "rfs_straight", "--world", "everyday", "--plants", "2", "--seeds", "0",
                 "--runs", "baseline,mpc",
                 "--out", str(out), "--workers", "2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["per_plant"]) == {"0", "1"}
    draws = [data["per_plant"][p]["draw"] for p in ("0", "1")]
    assert draws[0]["preset"] == "everyday" and draws[0]["payload_kg"] != draws[1]["payload_kg"]
    base = data["median"]["baseline"]["max_abs_lateral_error"]
    assert base["min"] <= base["median"] <= base["p90"] <= base["max"]
    values = [data["per_plant"][p]["per_seed"]["0"]["baseline"]["max_abs_lateral_error"] for p in ("0", "1")]
    assert base["max"] == max(values) and base["median"] == pytest.approx(np.median(values), rel=1e-5)
    assert data["median"]["mpc"]["off_road"] == 0
    assert (out / "compare_world.png").stat().st_size > 10_000
    assert (out / "plants" / "1" / "seeds" / "0" / "mpc.parquet").exists()
    assert "p90" in (out / "compare.md").read_text()

    # cut short (one run's log and the summary lost): refused without --resume, continued with it, the same
    args = ["compare", "--track", "rfs_straight", "--world", "everyday", "--plants", "2", "--seeds", "0",
            "--runs", "baseline,mpc", "--out", str(out), "--json"]
    (out / "plants" / "1" / "seeds" / "0" / "mpc.parquet").unlink()
    (out / "compare.json").unlink()
    assert main(args) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(args + ["--speed", "20", "--resume"]) == 2      # another plan
    assert "other spec.speed_override_m_s" in capsys.readouterr().err
    import shutil
    import simcar.resources
    tables = tmp_path / "data"
    shutil.copytree(simcar.resources.data_dir(), tables)
    (tables / "tuning" / "mpc.json").write_text((tables / "tuning" / "mpc.json").read_text() + "\n")
    with pytest.MonkeyPatch.context() as mp:   # a tuning rule run again since: its table is part of the plan
        mp.setattr(simcar.resources, "data_dir", lambda: tables)
        assert main(args + ["--resume"]) == 2
    assert "other tuning_tables_sha256.mpc.json" in capsys.readouterr().err
    assert main(args + ["--resume"]) == 0
    captured = capsys.readouterr()
    assert "resuming: 3 of 4 runs" in captured.err
    assert json.loads(captured.out) == data
    # a row added to the finished comparison: only its runs are driven, the others' figures stay
    assert main(args[:10] + ["baseline,no_delay,mpc"] + args[11:] + ["--resume"]) == 0
    captured = capsys.readouterr()
    assert "resuming: 4 of 6 runs" in captured.err
    grown = json.loads(captured.out)
    assert grown["median"]["mpc"] == data["median"]["mpc"] and "no_delay" in grown["median"]


def test_plants_need_a_varied_world(capsys):
    assert main(["compare", "--track", "rfs_straight", "--plants", "3"]) == 2
    assert "--world everyday" in capsys.readouterr().err
    assert main(["compare", "--runs", "baseline,fast"]) == 2
    assert "unknown run fast" in capsys.readouterr().err


def test_twenty_plants_cover_each_range():
    draws = [draw_plant(SimConfig().replace("world", preset="everyday", plant=i).world).to_dict() for i in range(20)]
    for name, (lo, hi) in PRESETS["everyday"].items():
        values = [d[name] for d in draws]
        assert max(values) - min(values) > 0.8 * (hi - lo), name
        assert len(set(values)) == 20
    # the same index is the same point of the unit cube on every preset: adverse's plant 3 is everyday's, worse off
    every, adverse = (draw_plant(SimConfig().replace("world", preset=p, plant=3).world) for p in ("everyday", "adverse"))
    assert every.payload_kg == adverse.payload_kg and adverse.road_friction < every.road_friction


def test_the_reidentified_mpc_is_told_what_identify_finds_on_each_plant(monkeypatch):
    """compare's mpc_reidentified row: the MPC told the identification made on the run's own plant (here a
    stand-in identification that names the plant), once per plant and process."""
    import simcar.experiments.contenders as compare
    import simcar.experiments.identify as identify
    calls = []

    def fake(cfg):
        calls.append(cfg.world.plant)
        return {"model_cornering_stiffness_front_n_rad": 50000.0 + cfg.world.plant}

    monkeypatch.setattr(identify, "reidentified_mpc", fake)
    monkeypatch.setattr(compare, "_reidentified_by_plant", {})
    told = []
    monkeypatch.setattr("simcar.sim.simulate", lambda track, cfg, **kw: told.append(cfg.mpc) or _Result())
    cfg = SimConfig().replace("world", preset="everyday")
    c = compare.Contender("mpc_reidentified", cfg.replace("control", tracker="mpc"), None, None, "x")
    for plant in (0, 1, 1):
        compare.run_contenders(load_track("rfs_straight"), [c], 0, plant=plant)
    assert calls == [0, 1]
    assert [m.model_cornering_stiffness_front_n_rad for m in told] == [50000.0, 50001.0, 50001.0]


class _Result:
    metrics, meta = {}, {}


def test_a_split_between_lanes_puts_the_left_wheels_on_the_left_lanes_friction():
    track = load_track("rfs_straight")
    cfg = SimConfig().replace("world", split_friction=0.3)
    with PyBulletPlant(track, cfg, 10.0) as plant:
        for _ in range(3):
            plant.step()
            assert plant.vehicle.gear.friction == [0.3, 1.0, 0.3, 1.0]
    both = SimConfig().replace("world", split_friction=0.3, wet_from_m=0.0, wet_friction=0.5)
    with PyBulletPlant(track, both, 10.0) as plant:
        plant.step()
        assert plant.vehicle.gear.friction == [0.5] * 4   # the wet part is wet on both sides
