"""The tuning rules' cases and stored tables (simcar.experiments.tuning): what a rule drives, what a table is keyed on."""
import simcar.sim
from simcar.experiments.compare import MAX_PLANTS
from simcar.config import SimConfig
from simcar.experiments.tuning import (MPC_FILE, TUNING_PLANTS, _run_case, stored_table, table_miss, tuning_cases)


def test_a_varied_world_tunes_over_plants_no_comparison_drives():
    nominal = tuning_cases(SimConfig())
    varied = tuning_cases(SimConfig().replace("world", preset="everyday"))
    assert len(varied) == 2 * len(nominal) and {c[3] for c in nominal} == {None}
    assert {c[3] for c in varied} == set(TUNING_PLANTS) and min(TUNING_PLANTS) >= MAX_PLANTS   # compare drives 0..N-1
    assert {c[:3] for c in varied} == {c[:3] for c in nominal}


def test_a_tuning_case_drives_its_plant_and_seed(monkeypatch):
    seen = []

    class Done:
        metrics = {"status": "completed"}

    def fake_simulate(track, cfg, **kwargs):
        seen.append(cfg)
        return Done()
    monkeypatch.setattr(simcar.sim, "simulate", fake_simulate)
    cfg = SimConfig().replace("world", preset="everyday")
    track, scale, seed, plant = tuning_cases(cfg)[1]
    _run_case((cfg, track, scale, seed, plant, None, None))
    assert (seen[0].world.plant, seen[0].world.preset, seen[0].run.seed) == (plant, "everyday", seed)


def test_tables_are_keyed_on_the_car_not_on_numerical_settings():
    cfg = SimConfig()
    assert stored_table(MPC_FILE, cfg) is not None
    assert stored_table(MPC_FILE, cfg.replace("actuator", substeps=2)) is not None   # the FIFO's substeps
    heavier = cfg.replace("vehicle", mass_kg=cfg.vehicle.mass_kg + 100)
    assert stored_table(MPC_FILE, heavier) is None and "vehicle.mass_kg" in table_miss(MPC_FILE, heavier)
