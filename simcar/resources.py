"""Where the data that ships inside the package lives: built-in tracks, the car's URDF, committed models.

Everything is found through `importlib.resources`, so a source checkout and an
installed wheel behave the same.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

_DATA = resources.files("simcar") / "data"


def data_dir() -> Path:
    """The package's data folder (a real directory: the package is never zipped)."""
    return Path(str(_DATA))


def tracks_dir() -> Path:
    """Built-in track files (`<name>.toml`)."""
    return data_dir() / "tracks"


def urdf_file() -> Path:
    """The MKZ-like car, `mkz.urdf` (written by tools/make_urdf.py)."""
    return data_dir() / "urdf" / "mkz.urdf"


def models_dir() -> Path:
    """Committed models (`tdnn`, `tdnn_paper`)."""
    return data_dir() / "models"


DEFAULT_MODEL_NAME = "tdnn"
PAPER_MODEL_NAME = "tdnn_paper"


def default_model_dir() -> Path:
    """The committed default model (default features)."""
    return models_dir() / DEFAULT_MODEL_NAME


def paper_model_dir() -> Path:
    """The committed paper-faithful model (steering-wheel angle, torque, vx)."""
    return models_dir() / PAPER_MODEL_NAME


def display_path(path: str | Path) -> str:
    """`path` as a user should read it: package data as `simcar/data/...`, anything else as given."""
    p = Path(path)
    try:
        return str(Path("simcar") / p.resolve().relative_to(data_dir().resolve().parent))
    except ValueError:
        return str(path)
