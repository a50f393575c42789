"""A tiny sweep grid (seconds): one plant variant, a 3-run collection, a 2-member 5-epoch model, a short track."""
import shutil
import textwrap
from pathlib import Path

from simcar.config import SimConfig
from simcar.experiments.sweep.grid import make_grid
from tiny import SHORT_TRACK_TOML, write_track


SWEEP_CFG = SimConfig().replace("sensors", preset="ideal")
"""The sweep tests' base config: ideal sensors, whose stored retuned trackers cover the sweep's dead times (under
the default rtk_ins only 0.15 s is stored, and another dead time runs the tracker rule: minutes)."""


def tiny_grid_values(folder: Path, seeds: int = 3) -> dict:
    track = write_track(folder, SHORT_TRACK_TOML, "short.toml")
    return {"tracks": [str(track)], "speeds_kmh": [25.0], "seeds": seeds, "kp": [0.5],
            "collect_runs_per_track": 1, "train_ensemble": 2, "train_max_epochs": 5,
            "axes": {"actuator.dead_time_s": [0.2]}}


def tiny_grid(folder: Path, seeds: int = 3):
    return make_grid(tiny_grid_values(folder, seeds), SWEEP_CFG)


def grid_toml(folder: Path, seeds: int = 3) -> Path:
    """The same grid as a --grid file."""
    v = tiny_grid_values(folder, seeds)
    path = folder / "grid.toml"
    path.write_text(textwrap.dedent(f"""\
        [sweep]
        tracks = ["{v['tracks'][0]}"]
        speeds_kmh = [25.0]
        seeds = {seeds}
        kp = [0.5]
        collect_runs_per_track = 1
        train_ensemble = 2
        train_max_epochs = 5
        actuator.dead_time_s = [0.2]
        """))
    return path


def reuse_plants(src: Path, dst: Path) -> None:
    """Copy the finished collections and models of one sweep folder into another (they are reused)."""
    dst.mkdir(parents=True, exist_ok=True)
    for plant in src.glob("plant_*"):
        shutil.copytree(plant, dst / plant.name)
