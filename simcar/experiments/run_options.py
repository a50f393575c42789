"""Turning command-line choices into a config: seed, --no-delay, --config, --speed."""
from __future__ import annotations

import math

from simcar.config import SimConfig, load_config
from simcar.errors import SimcarError


def config_from_args(config_path: str | None, seed: int, no_delay: bool = False) -> SimConfig:
    """The effective config of a run: defaults, then the TOML file, then the flags."""
    cfg = load_config(config_path)
    cfg = cfg.replace("run", seed=int(seed))
    if no_delay:
        cfg = cfg.replace("actuator", ideal=True)
    return cfg


def speed_from_kmh(speed_kmh: float | None) -> float | None:
    """--speed KMH as m/s (None keeps the track's profile)."""
    if speed_kmh is None:
        return None
    if not math.isfinite(speed_kmh) or speed_kmh <= 0 or speed_kmh > 150:
        raise SimcarError(f"--speed {speed_kmh} km/h is impossible; give a target between 1 and 150 km/h")
    return speed_kmh / 3.6
