"""Turning command-line choices into a config: seed, --no-delay, --dead-time/--lag/--rate-limit,
--config, --speed; and the one-line scenario a run states when it starts."""
from __future__ import annotations

import math

from simcar.config import SimConfig, load_config, to_toml
from simcar.errors import SimcarError

ACTUATOR_FLAGS = {
    # flag: (args attribute, [actuator] key, lowest, highest, lowest allowed)
    "--dead-time": ("dead_time", "dead_time_s", 0.0, 1.0, True),
    "--lag": ("lag", "lag_tau_s", 0.0, 1.0, True),
    "--rate-limit": ("rate_limit", "rate_limit_rad_s", 0.0, 100.0, False),
}
"""The actuator flags of drive, compare and collect: each overrides one [actuator] key (s, s, rad/s)."""


def actuator_overrides(args) -> dict[str, float]:
    """{[actuator] key: value} of the actuator flags given on the command line, range-checked."""
    out = {}
    for flag, (attr, key, lo, hi, lo_ok) in ACTUATOR_FLAGS.items():
        value = getattr(args, attr, None)
        if value is None:
            continue
        if not math.isfinite(value) or value > hi or value < lo or (value == lo and not lo_ok):
            low = f"{lo:g} <= x" if lo_ok else f"{lo:g} < x"
            raise SimcarError(f"{flag} {value:g} is out of range; give {low} <= {hi:g} ({key})")
        out[key] = float(value)
    return out


def config_from_args(config_path: str | None, seed: int, no_delay: bool = False,
                     actuator: dict[str, float] | None = None, sensors: str | None = None) -> SimConfig:
    """The effective config of a run: defaults, then the TOML file, then the flags (`sensors`: a
    `[sensors] preset`)."""
    cfg = load_config(config_path)
    if sensors is not None:
        cfg = cfg.replace("sensors", preset=sensors)
    cfg = cfg.replace("run", seed=check_seed(seed))
    if actuator:
        if no_delay:
            flags = ", ".join(f for f, spec in ACTUATOR_FLAGS.items() if spec[1] in actuator)
            raise SimcarError(f"--no-delay is the ideal actuator (no dead time, lag or rate limit); drop {flags} "
                              "or --no-delay")
        cfg = cfg.replace("actuator", **actuator)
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


def scenario(track, cfg: SimConfig, speed_kmh: float | None, model: str | None = None,
             compensator: str | None = None, tracker: str | None = None) -> dict:
    """What a run is: track, target speed, actuator, seed, tracker and compensator (the learned model's
    folder, or a plug-in's name) (SI units, speed in km/h)."""
    a = cfg.actuator
    return {"track": track.name, "track_source": track.source,
            "speed_kmh": speed_kmh if speed_kmh is not None else "track profile",
            "track_max_speed_kmh": float(track.speed_m_s.max()) * 3.6,
            "dead_time_s": 0.0 if a.ideal else a.dead_time_s, "lag_tau_s": 0.0 if a.ideal else a.lag_tau_s,
            "rate_limit_rad_s": None if a.ideal else a.rate_limit_rad_s, "ideal_actuator": a.ideal,
            "seed": cfg.run.seed, "model": None if model is None else str(model),
            "compensator": compensator if compensator else ("learned" if model is not None else None),
            "tracker": tracker or cfg.control.tracker}


def scenario_line(sc: dict) -> str:
    """One line stating a scenario and its units (what a run prints when it starts)."""
    speed = (f"{sc['speed_kmh']:g} km/h" if not isinstance(sc["speed_kmh"], str)
             else f"the track's profile (up to {sc['track_max_speed_kmh']:.0f} km/h)")
    csv_note = " (CSV speed column read in m/s)" if str(sc["track_source"]).lower().endswith(".csv") else ""
    actuator = ("ideal actuator" if sc["ideal_actuator"] else
                f"dead time {sc['dead_time_s']:g} s, lag {sc['lag_tau_s']:g} s, rate limit "
                f"{sc['rate_limit_rad_s']:g} rad/s")
    model = (f", model {sc['model']}" if sc["model"] else
             f", compensator {sc['compensator']}" if sc.get("compensator") else ", no compensator")
    tracker = f", tracker {sc['tracker']}" if sc.get("tracker", "preview") != "preview" else ""
    return (f"track {sc['track']} ({sc['track_source']}){csv_note}, speed {speed}, {actuator}, seed {sc['seed']}"
            f"{tracker}{model}; errors in m, steering oscillation in rad/s")


def main_config(args) -> int:
    """`simcar config --show [--config F]`: the effective config as TOML on stdout."""
    if not args.show:
        raise SimcarError("nothing to do; pass --show to print the effective config")
    source = args.config or "the defaults of simcar/config.py"
    cfg = load_config(args.config)
    if args.sensors is not None:
        cfg = cfg.replace("sensors", preset=args.sensors)
    print(f"# simcar effective config: {source}\n{to_toml(cfg)}", end="")
    return 0
