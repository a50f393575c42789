"""Tiny inputs for the hardening tests: a three-run collection and a 2-member TDNN (a few seconds)."""
from pathlib import Path

from simcar.experiments.collect import collect
from simcar.config import SimConfig
from simcar.learn.training_logs import load_logs
from simcar.learn.nn.artifact import save_artifact
from simcar.learn.nn.data import ERROR_COLUMNS, resolve_features
from simcar.learn.nn.train import train_model

TINY_TRACKS = ("rfs_straight", "rfs_uturn", "rfs_slope")
TINY_MODEL = {"arch": "tdnn", "ensemble": 2, "max_epochs": 30, "horizon": 4, "seed": 0}

SHORT_DLC_TOML = """\
# the first 100 m of the double lane change: the whole manoeuvre, half the straight after it
[track]
name = "dlc_100"
road_width_m = 11.0
speed_kmh = 30.0
max_lateral_accel_m_s2 = 9.0
[[segment]]
kind = "dlc"
length_m = 100.0
"""

SHORT_TRACK_TOML = """\
# 40 m straight, a gentle 30 m bend: a run of a few seconds
[track]
name = "short"
road_width_m = 7.4
speed_kmh = 30.0
[[segment]]
kind = "straight"
length_m = 40.0
[[segment]]
kind = "arc"
radius_m = 40.0
angle_deg = 45.0
transition_m = 5.0
"""


def tiny_collection(out: Path, cfg: SimConfig | None = None, tracks=TINY_TRACKS, runs: int = 1) -> Path:
    """`collect` one run per track (default config, seed 0) into `out`."""
    collect(out, list(tracks), runs, cfg or SimConfig(), workers=1, progress=False, test_runs_per_track=0)
    return out


def train_tiny(collection: Path, out: Path, **overrides) -> Path:
    """Train the tiny TDNN (TINY_MODEL, with `overrides`) on a collection folder; save it to `out`."""
    settings = dict(TINY_MODEL, **overrides)
    feats = resolve_features(None)
    logs = load_logs([collection], feats + ERROR_COLUMNS + ("steering_wheel_angle_cmd",))
    art = train_model(logs, settings["arch"], feats, None, settings["horizon"], settings["ensemble"],
                      settings["seed"], settings["max_epochs"])
    return save_artifact(art, out)


def write_track(folder: Path, text: str, name: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def copy_and_altered(model_dir: Path, tmp_path: Path) -> tuple[Path, Path]:
    """(a byte-identical copy of the model in `model_dir`, the same model with one weight changed by
    1e-3): the same model elsewhere, and another one, for what is matched to a model by its weights."""
    import shutil

    from simcar.learn.nn.artifact import load_artifact
    copy_dir = tmp_path / "copy"
    shutil.copytree(model_dir, copy_dir)
    art = load_artifact(model_dir)
    name = sorted(art.params)[0]
    art.params[name] = art.params[name] + 1e-3
    return copy_dir, save_artifact(art, tmp_path / "altered")
