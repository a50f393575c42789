"""The sweep grid: which plant variants, collections, trainings, gain searches and cells a sweep runs.

A grid file (`simcar sweep --grid FILE.toml`) has one `[sweep]` table. Its dotted keys
`section.key` (any key of simcar.config but run.seed) map to lists of values and are the
plant and controller axes; `tracks`, `speeds_kmh`, `seeds` give the evaluation; `kp` the
grid the gain rule searches; `collect_runs_per_track`, `train_ensemble`, `train_max_epochs`
size each collection and training; `world` and `plants` drive every cell on plants 0..plants-1 of
a `[world]` preset (the collections, trainings and gain searches stay on the config's car: the
controllers keep what was identified there). Cells whose config differs only in the compensator
section share a collection and a model; cells with the same config share a gain search.
Everything is keyed by a hash of what it depends on, so a key never changes with the
backend, the worker count or the order of completion.
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from simcar import __version__
from simcar.config import WORLD_PRESETS, SimConfig, from_dict, read_toml
from simcar.errors import SimcarError
from simcar.experiments.collect import DEFAULT_MINUTES, DEFAULT_TRACKS, runs_for_minutes
from simcar.plant.tracks import load_track

SWEEP_KP = (0.25, 0.5, 0.75)
"""The kp grid the gain rule searches for each plant variant."""
DEFAULTS: dict[str, Any] = {"tracks": ["dlc", "iso_lane_change", "slalom", "crest_road"], "speeds_kmh": [20.0, 30.0, 40.0], "seeds": 3,
                            "axes": {"actuator.dead_time_s": [0.10, 0.20, 0.30]},
                            "kp": list(SWEEP_KP), "collect_runs_per_track": runs_for_minutes(list(DEFAULT_TRACKS), DEFAULT_MINUTES, 0.05),
                            "train_ensemble": 10, "train_max_epochs": None, "world": "nominal", "plants": 1}
SETTINGS = ("tracks", "speeds_kmh", "seeds", "kp", "collect_runs_per_track", "train_ensemble", "train_max_epochs",
            "world", "plants")
MAX_PLANTS = 200
"""`plants` at most."""
SIM_REALTIME_FACTOR = 100.0
"""Simulated seconds per CPU second of one run (measured: 90-150x on one Xeon core); for the estimate only."""


@dataclass(frozen=True)
class Grid:
    """What the user varies; `axes` maps `section.key` to its values, in the file's order."""

    tracks: tuple[str, ...]
    speeds_kmh: tuple[float, ...]
    seeds: int
    axes: dict[str, tuple[Any, ...]]
    kp: tuple[float, ...]
    collect_runs_per_track: int
    train_ensemble: int
    train_max_epochs: int | None
    world: str = "nominal"
    plants: int = 1

    def cell_plants(self) -> list[int | None]:
        """The world plants each cell is driven on (None: the config's own car, no world draw)."""
        return [None] if self.world == "nominal" else list(range(self.plants))


@dataclass
class Plan:
    """The work of one sweep: collections (and their trainings), gain searches, cells."""

    grid: Grid
    collections: dict[str, SimConfig] = field(default_factory=dict)
    gain_searches: dict[str, tuple[str, SimConfig]] = field(default_factory=dict)
    cells: list[dict[str, Any]] = field(default_factory=list)


def config_keys() -> dict[str, list[str]]:
    """Every `section.key` of simcar.config, by section."""
    cfg = SimConfig()
    return {f.name: [k.name for k in dataclasses.fields(getattr(cfg, f.name))] for f in dataclasses.fields(cfg)}


def _axes_from_table(table: dict[str, Any], where: str) -> dict[str, list[Any]]:
    known = config_keys()
    axes: dict[str, list[Any]] = {}
    for section, keys in table.items():
        if section in SETTINGS:
            continue
        if section not in known or not isinstance(keys, dict):
            raise SimcarError(f"{where}: unknown key {section!r}; give {', '.join(SETTINGS)} or section.key = [values] "
                              f"with a section of {', '.join(known)}")
        for key, values in keys.items():
            name = f"{section}.{key}"
            if key not in known[section] or name == "run.seed":
                raise SimcarError(f"{where}: unknown or fixed key {name!r}; known [{section}] keys: "
                                  f"{', '.join(k for k in known[section] if f'{section}.{k}' != 'run.seed')}")
            if not isinstance(values, list) or not values:
                raise SimcarError(f"{where}: {name} must be a non-empty list, e.g. {name} = [0.1, 0.2]")
            axes[name] = values
    return axes


def load_grid_file(path: str | Path | None) -> dict[str, Any]:
    """The `[sweep]` table of a grid file as {setting: value, "axes": {...}} ({} without a file)."""
    if path is None:
        return {}
    path = Path(path)
    data = read_toml(path, "grid")
    if set(data) != {"sweep"} or not isinstance(data["sweep"], dict):
        raise SimcarError(f"grid file {path} must hold exactly one [sweep] table")
    table = data["sweep"]
    out = {k: table[k] for k in SETTINGS if k in table}
    axes = _axes_from_table(table, f"grid file {path} [sweep]")
    if axes:
        out["axes"] = axes
    return out


def make_grid(values: dict[str, Any], base: SimConfig) -> Grid:
    """A validated Grid from settings (missing ones take DEFAULTS); bad values raise SimcarError."""
    v = dict(DEFAULTS, **values)
    seeds, runs, ens, epochs = v["seeds"], v["collect_runs_per_track"], v["train_ensemble"], v["train_max_epochs"]
    for name, n, lo, hi in (("seeds", seeds, 1, 1000), ("collect_runs_per_track", runs, 1, 100),
                            ("train_ensemble", ens, 1, 100), ("train_max_epochs", epochs, 1, 100000)):
        if n is None and name == "train_max_epochs":
            continue
        if isinstance(n, bool) or not isinstance(n, int) or not lo <= n <= hi:
            raise SimcarError(f"sweep {name} = {n!r} must be an integer between {lo} and {hi}")
    for s in v["speeds_kmh"]:
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or not 0 < s <= 150:
            raise SimcarError(f"speed {s} km/h is impossible; give values between 1 and 150 km/h")
    for k in v["kp"]:
        if isinstance(k, bool) or not isinstance(k, (int, float)) or not math.isfinite(k) or not 0 <= k <= 10:
            raise SimcarError(f"sweep kp {k} is impossible; give values between 0 and 10")
    if v["world"] not in WORLD_PRESETS:
        raise SimcarError(f"sweep world = {v['world']!r} is unknown; choose one of {', '.join(WORLD_PRESETS)}")
    plants = v["plants"]
    if isinstance(plants, bool) or not isinstance(plants, int) or not 1 <= plants <= MAX_PLANTS:
        raise SimcarError(f"sweep plants = {plants!r} must be an integer between 1 and {MAX_PLANTS}")
    if plants > 1 and v["world"] == "nominal":
        raise SimcarError('sweep plants draws cars of a world preset; the "nominal" world is one car: give world = '
                          '"everyday" or "adverse" (--world)')
    if not v["tracks"] or not v["speeds_kmh"] or not v["kp"]:
        raise SimcarError("sweep tracks, speeds_kmh and kp each need at least one value")
    for t in v["tracks"]:
        load_track(t)
    axes = {}
    for name, values in v["axes"].items():
        if name == "actuator.dead_time_s":
            for d in values:
                if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or not 0 <= d <= 1:
                    raise SimcarError(f"dead time {d} s is impossible; give values between 0 and 1 s")
        section, key = name.split(".")
        # type and range of every value through simcar.config, before any work starts
        axes[name] = tuple(getattr(getattr(from_dict({section: {key: x}}, base), section), key) for x in values)
    return Grid(tuple(map(str, v["tracks"])), tuple(float(s) for s in v["speeds_kmh"]), seeds, axes,
                tuple(float(k) for k in v["kp"]), runs, ens, epochs, str(v["world"]), plants)


def digest(obj: Any) -> str:
    """A short stable hash of a JSON-able object."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:12]


def plan(grid: Grid, base: SimConfig) -> Plan:
    """Every collection, gain search and cell of the grid, in a fixed order."""
    out = Plan(grid)
    collect_fp = {t: load_track(t).fingerprint for t in DEFAULT_TRACKS}
    eval_fp = {t: load_track(t).fingerprint for t in grid.tracks}
    names = list(grid.axes)
    variants = []
    for combo in itertools.product(*(grid.axes[n] for n in names)):
        data: dict[str, dict[str, Any]] = {}
        for name, value in zip(names, combo):
            section, key = name.split(".")
            data.setdefault(section, {})[key] = value
        variants.append((dict(zip(names, combo)), from_dict(data, base)))
    for params, cfg in variants:
        plant = {s: v for s, v in cfg.to_dict().items() if s != "compensator"}
        ckey = digest({"plant": plant, "tracks": collect_fp, "runs": grid.collect_runs_per_track,
                       "ensemble": grid.train_ensemble, "epochs": grid.train_max_epochs, "simcar": __version__})
        out.collections.setdefault(ckey, cfg)
        gkey = digest({"collection": ckey, "config": cfg.to_dict(), "kp": grid.kp})
        out.gain_searches.setdefault(gkey, (ckey, cfg))
        for t in grid.tracks:
            for v in grid.speeds_kmh:
                for k in range(grid.seeds):
                    seed = cfg.run.seed + k
                    for plant in grid.cell_plants():
                        where = "" if plant is None else f"|{grid.world}{plant}"
                        cell = {"key": f"{Path(t).stem}|{v:g}kmh|seed{seed}{where}|{digest([gkey, eval_fp[t]])}",
                                "track": t, "dead_time_s": cfg.actuator.dead_time_s, "speed_kmh": v, "seed": seed,
                                "params": params, "collection": ckey, "gain_search": gkey}
                        if plant is not None:
                            cell.update(world=grid.world, plant=plant)
                        out.cells.append(cell)
    return out


def _duration_s(track_name: str, speed_kmh: float | None = None) -> float:
    track = load_track(track_name)
    length = float(np.sum(np.linalg.norm(np.diff(track.xyz, axis=0), axis=1)))
    return length / (speed_kmh / 3.6 if speed_kmh else float(np.mean(track.speed_m_s)))


def estimate_cpu_s(p: Plan) -> dict[str, float]:
    """Rough CPU seconds per stage, from the simulated time at SIM_REALTIME_FACTOR (training: ~1 s a member)."""
    rfs = sum(_duration_s(t) for t in DEFAULT_TRACKS)
    g = p.grid
    return {"collect": len(p.collections) * g.collect_runs_per_track * rfs / SIM_REALTIME_FACTOR,
            "train": len(p.collections) * g.train_ensemble * 1.0,
            "gains": 0.0 if len(g.kp) == 1 else
            len(p.gain_searches) * 2 * rfs * (1 + len(g.kp)) / SIM_REALTIME_FACTOR,
            "cells": sum(4 * _duration_s(c["track"], c["speed_kmh"]) for c in p.cells) / SIM_REALTIME_FACTOR}


def plan_text(p: Plan, done: int = 0) -> str:
    """The plan as printed before a sweep runs."""
    est = estimate_cpu_s(p)
    axes = "; ".join(f"{k} = {list(v)}" for k, v in p.grid.axes.items()) or "no plant axes"
    return (f"sweep plan: {len(p.cells)} cells ({done} already finished), {len(p.collections)} collections, "
            f"{len(p.collections)} trainings, {len(p.gain_searches)} gain searches; {axes}; "
            f"tracks {', '.join(p.grid.tracks)} x speeds {list(p.grid.speeds_kmh)} km/h x {p.grid.seeds} seeds; "
            f"estimated CPU time {sum(est.values()) / 60:.1f} min ("
            + ", ".join(f"{k} {v:.0f} s" for k, v in est.items()) + ")")
