"""Turning command-line choices into a config: seed, --no-delay, --config, --speed."""
from __future__ import annotations

import math

from simcar.config import SimConfig, load_config
from simcar.errors import SimcarError


def config_from_args(config_path: str | None, seed: int, no_delay: bool = False) -> SimConfig:
    """The effective config of a run: defaults, then the TOML file, then the flags."""
    cfg = load_config(config_path)
    cfg = cfg.replace("run", seed=check_seed(seed))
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


MAX_SEED = 2 ** 31 - 1000
"""Seeds run from 0 to this (derived seeds add up to a few thousand)."""


def check_seed(seed: int) -> int:
    """A seed in range, or a one-line SimcarError."""
    if not 0 <= int(seed) <= MAX_SEED:
        raise SimcarError(f"--seed {seed} is out of range; give a whole number from 0 to {MAX_SEED}")
    return int(seed)


def parse_seeds(text: str) -> list[int]:
    """--seeds as `0-4` (a range, both ends included), `0,3,7` or `5`."""
    try:
        if "-" in text.strip("-"):
            lo, hi = (int(x) for x in text.split("-"))
            seeds = list(range(lo, hi + 1))
        else:
            seeds = [int(x) for x in text.split(",")]
    except ValueError:
        raise SimcarError(f"--seeds {text!r} is not a seed list; give a range like 0-4 or a list like 0,3,7") from None
    if not seeds or len(seeds) > 100:
        raise SimcarError(f"--seeds {text!r} gives {len(seeds)} seeds; give 1 to 100")
    return [check_seed(s) for s in seeds]
