"""Config: defaults, TOML overrides, and every impossible or malformed input is a SimcarError."""
import dataclasses

import pytest

from simcar.config import SimConfig, from_dict, load_config, physics_steps_per_tick
from simcar.errors import SimcarError


def write(tmp_path, text, name="cfg.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_defaults_are_the_mkz_and_the_paper():
    cfg = load_config(None)
    assert cfg == SimConfig()
    assert cfg.vehicle.wheelbase_m == 2.85
    assert cfg.vehicle.steering_ratio == 14.8
    assert cfg.vehicle.max_swa_rad == 8.2
    assert cfg.control.control_period_s == 0.05
    assert cfg.physics_steps_per_tick == 4   # 80 Hz plant steps, 20 Hz control
    assert cfg.control.physics_hz * cfg.control.solver_substeps == 480.0   # Bullet integrates at 480 Hz


def test_toml_overrides_only_the_keys_given(tmp_path):
    cfg = load_config(write(tmp_path, "[actuator]\ndead_time_s = 0.3\n[run]\nseed = 7\n"))
    assert cfg.actuator.dead_time_s == 0.3
    assert cfg.run.seed == 7
    assert cfg.actuator.rate_limit_rad_s == SimConfig().actuator.rate_limit_rad_s
    assert cfg.vehicle == SimConfig().vehicle


def test_an_integer_is_accepted_for_a_float_key(tmp_path):
    cfg = load_config(write(tmp_path, "[vehicle]\nmass_kg = 1800\n"))
    assert cfg.vehicle.mass_kg == 1800.0 and isinstance(cfg.vehicle.mass_kg, float)


def test_config_round_trips_through_to_dict():
    cfg = SimConfig().replace("actuator", dead_time_s=0.15)
    assert from_dict(cfg.to_dict()) == cfg


def test_config_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SimConfig().run.seed = 3


@pytest.mark.parametrize("text, words", [
    ("[wheels]\nx = 1\n", "unknown table"),
    ("[vehicle]\nwheel_base = 2.9\n", "unknown key"),
    ("[vehicle]\nmass_kg = \"heavy\"\n", "must be a number"),
    ("[vehicle]\nmass_kg = true\n", "must be a number"),
    ("[run]\nseed = 1.5\n", "must be an integer"),
    ("[actuator]\nideal = 1\n", "true or false"),
    ("[actuator]\ndead_time_s = -0.1\n", "dead_time_s"),
    ("[actuator]\nrate_limit_rad_s = 0.0\n", "rate_limit_rad_s"),
    ("[actuator]\nsubsteps = 0\n", "substeps"),
    ("[vehicle]\nmass_kg = -5.0\n", "mass_kg"),
    ("[vehicle]\nmass_kg = nan\n", "finite"),
    ("[control]\nphysics_hz = 250.0\n", "whole number of physics steps"),
    ("[control]\ncontrol_period_s = 0.033\n", "whole number of physics steps"),
    ("[control]\ncontrol_period_s = 0.001\n", "whole number of physics steps"),
    ("vehicle = 3\n", "must be a table"),
    ("[control\n", "not valid TOML"),
])
def test_bad_config_is_a_simcar_error(tmp_path, text, words):
    with pytest.raises(SimcarError, match=words):
        load_config(write(tmp_path, text))


def test_missing_config_file_and_directory_are_errors(tmp_path):
    with pytest.raises(SimcarError, match="does not exist"):
        load_config(tmp_path / "nope.toml")
    with pytest.raises(SimcarError, match="directory"):
        load_config(tmp_path)


def test_replace_validates():
    with pytest.raises(SimcarError, match="dead_time_s"):
        SimConfig().replace("actuator", dead_time_s=-0.01)


@pytest.mark.parametrize("period, hz, n", [(0.05, 240.0, 12), (0.05, 200.0, 10), (0.1, 240.0, 24),
                                           (0.05, 20.0, 1)])
def test_physics_steps_per_tick(period, hz, n):
    assert physics_steps_per_tick(period, hz) == n


@pytest.mark.parametrize("period, hz", [(0.05, 250.0), (0.05, 10.0), (0.0, 240.0), (0.05, -240.0)])
def test_period_not_a_multiple_of_the_step_is_an_error(period, hz):
    with pytest.raises(SimcarError, match="whole number"):
        physics_steps_per_tick(period, hz)


def test_first_landing_preset_is_the_old_plant_and_differs_from_the_default_only_there():
    from pathlib import Path
    preset = load_config(Path(__file__).parents[1] / "examples" / "first_landing_plant.toml")
    assert (preset.vehicle.tyre_model, preset.actuator.model, preset.actuator.dead_time_s) == ("contact", "dead_time", 0.2)
    default = SimConfig()
    assert (default.vehicle.tyre_model, default.actuator.model) == ("fiala", "eps")
    assert preset.replace("vehicle", tyre_model="fiala", suspension="raycast").replace(
        "actuator", model="eps", dead_time_s=default.actuator.dead_time_s) == default
