"""Where the car's URDF, the built-in tracks, the committed models and the tuning tables live.

In a checkout they are the repository's top-level folders `urdf/`, `tracks/` and `models/` (the one
copy of each; an editable install reads them there). A built wheel carries them as package data under
`simcar/data/` (setup.py copies the three folders in at build time), found through
`importlib.resources`, so an installed `simcar` works from any folder. The tuning tables
(`simcar/data/tuning/`) are package data in both: they are the code's frozen choices (what the
tuning rules picked), read by the code and regenerated only by tools/tune_*.py.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

_PACKAGE_DATA = Path(str(resources.files("simcar") / "data"))
_CHECKOUT = Path(__file__).resolve().parents[1]
SHIPPED = ("urdf", "tracks", "models")
"""The top-level folders of the repository that a wheel carries as `simcar/data/<folder>`."""


def _is_checkout() -> bool:
    return (_CHECKOUT / "pyproject.toml").is_file() and all((_CHECKOUT / name).is_dir() for name in SHIPPED)


def shipped_dir(name: str) -> Path:
    """One of SHIPPED: the checkout's top-level folder, or the installed package's copy."""
    return (_CHECKOUT if _is_checkout() else _PACKAGE_DATA) / name


def data_dir() -> Path:
    """The package's own data folder (the tuning tables)."""
    return _PACKAGE_DATA


def tracks_dir() -> Path:
    """Built-in track files (`<name>.toml`)."""
    return shipped_dir("tracks")


def urdf_file() -> Path:
    """The MKZ-like car, `mkz.urdf` (written by tools/make_urdf.py)."""
    return shipped_dir("urdf") / "mkz.urdf"


def models_dir() -> Path:
    """Committed models (`tdnn`, `tdnn_paper`)."""
    return shipped_dir("models")


DEFAULT_MODEL_NAME = "tdnn"
PAPER_MODEL_NAME = "tdnn_paper"


def default_model_dir() -> Path:
    """The committed default model (default features)."""
    return models_dir() / DEFAULT_MODEL_NAME


def paper_model_dir() -> Path:
    """The committed paper-faithful model (steering-wheel angle, torque, vx)."""
    return models_dir() / PAPER_MODEL_NAME


def mpc_model_dir() -> Path:
    """The committed learned compensator trained on the delay-aware MPC's own closed-loop runs."""
    return models_dir() / "tdnn_mpc"


def arx_model_dir() -> Path:
    """The committed linear ARX predictor (`simcar train --arch arx`), the simplest learner the networks must beat."""
    return models_dir() / "arx"


def residual_model_dir() -> Path:
    """The committed learned residual of the identified actuator model (for `[mpc] actuator_residual_model`)."""
    return models_dir() / "actuator_residual"


def display_path(path: str | Path) -> str:
    """`path` as a user should read it: shipped data relative to the checkout (`models/tdnn`) or to the
    installed package's folder (`simcar/data/models/tdnn`), anything else as given."""
    p = Path(path).resolve()
    for root in (_CHECKOUT, _PACKAGE_DATA.parents[1]):
        try:
            rel = p.relative_to(root.resolve())
        except ValueError:
            continue
        if rel.parts and rel.parts[0] in SHIPPED + ("simcar",):
            return str(rel)
    return str(path)
