"""`simcar import`: Dataspeed drive-by-wire bags to simcar Parquet logs on the 20 Hz control grid.

Every signal is linearly interpolated onto t = t0 + k * 0.05 s, t0 the first
steering report kept; `t` in the log starts at 0 and the bag's clock time of
row 0 is in the metadata. A clock jump (a stamp going back, or a gap longer than
`max_gap_s`) splits a topic into stretches; the longest steering stretch is kept
and the rest skipped with a warning. Columns a real log cannot measure (the
planner's desired yaw rate and curvature preview, path errors, compensation) are
left out, and the metadata lists them. The nominal command is the recorded
command (`cmd`, right for a car driven without a compensator), rebuilt from the
twist command with the Dataspeed yaw-control formula (`twist`), or left out.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from simcar import __version__
from simcar.output.json_format import dumps
from simcar.config import ControlParams, VehicleParams
from simcar.control.drive_by_wire import DbwSteering
from simcar.errors import SimcarError
from simcar.integrations.bag_read import REQUIRED_ROLE, ROLES, BagContents, Series, parse_topic_map, read_bag
from simcar.logs import EXTRA_COLUMNS, REQUIRED_COLUMNS, write_log

PERIOD_S = 0.05
"""The control grid (20 Hz), the same as simcar's simulated logs."""
MAX_GAP_S = 0.5
"""A topic silent for longer than this (or a stamp going back) is a clock jump or a dropout."""
MIN_COVERAGE = 0.5
"""An optional topic covering less than this share of the steering stretch is skipped, not cut to."""
EDGE_S = 1e-4
"""A grid row this close outside a topic's first or last stamp still counts as covered (stamp rounding)."""
MIN_ROWS = 20
NOMINAL_SOURCES = ("cmd", "twist", "none")
EARTH_RADIUS_M = 6378137.0
IMPORT_REQUIRED = ("t", "steering_wheel_angle", "steering_wheel_angle_cmd", "steering_wheel_torque", "speed")
"""Columns every imported log holds (from the steering report)."""


def segments(t: np.ndarray, max_gap_s: float) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of `t` (recording order) free of backward stamps and gaps > max_gap_s."""
    dt = np.diff(t)
    cuts = np.flatnonzero((dt <= 0) | (dt > max_gap_s)) + 1
    bounds = np.concatenate([[0], cuts, [len(t)]])
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b - a >= 2]


def _longest(t: np.ndarray, segs: list[tuple[int, int]]) -> tuple[int, int]:
    return max(segs, key=lambda s: t[s[1] - 1] - t[s[0]])


def _best_overlap(t: np.ndarray, segs: list[tuple[int, int]], lo: float, hi: float) -> tuple[tuple[int, int], float]:
    """The stretch overlapping [lo, hi] most, and the overlapping length (s)."""
    def overlap(s: tuple[int, int]) -> float:
        return max(0.0, min(hi, t[s[1] - 1]) - max(lo, t[s[0]]))
    best = max(segs, key=overlap) if segs else (0, 0)
    return best, (overlap(best) if segs else 0.0)


def _longest_true_run(mask: np.ndarray) -> tuple[int, int]:
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    starts, stops = edges[::2], edges[1::2]
    if len(starts) == 0:
        return 0, 0
    i = int(np.argmax(stops - starts))
    return int(starts[i]), int(stops[i])


def resample(contents: BagContents, max_gap_s: float = MAX_GAP_S) -> tuple[float, dict[str, np.ndarray], list[str]]:
    """The bag's signals on the control grid: (clock time of row 0 in s, columns, warnings)."""
    warnings = list(contents.warnings)
    steer = contents.series[REQUIRED_ROLE]
    segs = segments(steer.t, max_gap_s)
    if not segs:
        raise SimcarError(f"steering report stamps on {steer.topic} never advance; the bag's clock is broken")
    a, b = _longest(steer.t, segs)
    lo, hi = steer.t[a], steer.t[b - 1]
    if len(segs) > 1 or a > 0 or b < len(steer.t):
        warnings.append(f"clock jump or gap > {max_gap_s:g} s in {steer.topic}: kept {hi - lo:.1f} s "
                        f"(messages {a}..{b - 1}), skipped {len(steer.t) - (b - a)} steering message(s)")
    grid = PERIOD_S * np.arange(int(math.floor((hi - lo) / PERIOD_S + 1e-9)) + 1)   # s after lo
    kept: dict[str, tuple[Series, int, int]] = {REQUIRED_ROLE: (steer, a, b)}
    for role, s in contents.series.items():
        if role == REQUIRED_ROLE:
            continue
        (sa, sb), length = _best_overlap(s.t, segments(s.t, max_gap_s), lo, hi)
        if length < MIN_COVERAGE * (hi - lo):
            warnings.append(f"skipped {role}: {s.topic} covers {length:.1f} s of the {hi - lo:.1f} s steering "
                            "stretch (clock jump, gap or different clock)")
            continue
        kept[role] = (s, sa, sb)
    ok = np.ones(len(grid), bool)
    for s, sa, sb in kept.values():
        ok &= (grid >= s.t[sa] - lo - EDGE_S) & (grid <= s.t[sb - 1] - lo + EDGE_S)
    r0, r1 = _longest_true_run(ok)
    if r1 - r0 < MIN_ROWS:
        raise SimcarError(f"only {r1 - r0} rows of {PERIOD_S:g} s where all topics overlap; the bag is too "
                          "short or its topics use different clocks")
    if r1 - r0 < len(grid):
        warnings.append(f"trimmed {(len(grid) - (r1 - r0)) * PERIOD_S:.2f} s at the ends where not every "
                        f"topic ({', '.join(kept)}) has data")
    grid = grid[r0:r1]
    columns: dict[str, np.ndarray] = {"t": PERIOD_S * np.arange(len(grid))}
    for s, sa, sb in kept.values():
        ts = s.t[sa:sb] - lo
        for name, v in s.values.items():
            columns[name] = np.interp(grid, ts, v[sa:sb])
    return float(lo + grid[0]), columns, warnings


def _quaternion_angles(c: dict[str, np.ndarray]) -> None:
    """Normalise interpolated quaternions; add yaw, roll and pitch (rad)."""
    q = np.stack([c["qx"], c["qy"], c["qz"], c["qw"]])
    q /= np.linalg.norm(q, axis=0)
    x, y, z, w = q
    c.update(qx=x, qy=y, qz=z, qw=w,
             yaw=np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
             roll=np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
             pitch=np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0)))


def derive(c: dict[str, np.ndarray], nominal: str) -> dict[str, str]:
    """Add the columns that follow from measured ones, in place; returns what came from where."""
    sources: dict[str, str] = {}
    if "vx" not in c:
        c["vx"] = c["speed"].copy()
        sources["vx"] = "steering report speed (no twist topic)"
    for axis in ("x", "y", "z"):
        twist = c.pop(f"twist_w{axis}", None)
        if f"w{axis}" not in c and twist is not None:
            c[f"w{axis}"] = twist
            sources[f"w{axis}"] = "twist angular velocity (no IMU)"
    if "wz" in c:
        wz = c["wz"]
        c["turning_radius"] = np.where(np.abs(wz) > 1e-3, c["vx"] / np.where(np.abs(wz) > 1e-3, wz, 1.0),
                                       np.copysign(1e4, np.where(wz == 0, 1.0, wz)))
        sources["turning_radius"] = "vx / wz"
    if "qw" in c:
        _quaternion_angles(c)
    elif "latitude" in c:
        lat0, lon0, alt0 = c["latitude"][0], c["longitude"][0], c["altitude"][0]
        c["x"] = EARTH_RADIUS_M * math.cos(math.radians(lat0)) * np.radians(c.pop("longitude") - lon0)
        c["y"] = EARTH_RADIUS_M * np.radians(c.pop("latitude") - lat0)
        c["z"] = c.pop("altitude") - alt0
        sources["x"] = f"GPS fix, local east/north metres from ({lat0:.7f}, {lon0:.7f})"
    if nominal == "cmd":
        c["steering_wheel_angle_cmd_nominal"] = c["steering_wheel_angle_cmd"].copy()
        sources["steering_wheel_angle_cmd_nominal"] = "steering_wheel_angle_cmd (no compensator while recording)"
    elif nominal == "twist":
        if "yaw_rate_des" not in c:
            raise SimcarError("--nominal twist needs the twist command topic (role twist_cmd, default "
                              f"{ROLES['twist_cmd'].topic}); map it with --topic twist_cmd=TOPIC or use --nominal cmd")
        dbw = DbwSteering(VehicleParams(), ControlParams())
        c["steering_wheel_angle_cmd_nominal"] = np.array([
            dbw.nominal_swa_rad(w, v, vx, wz) for w, v, vx, wz in
            zip(c["yaw_rate_des"], c["v_des"], c["vx"], c.get("wz", c["yaw_rate_des"]))])
        sources["steering_wheel_angle_cmd_nominal"] = "Dataspeed yaw control on the twist command " \
                                                      "(simcar's default steering ratio, wheelbase, gain)"
    return sources


def output_path(bag: Path, out_dir: Path) -> Path:
    return out_dir / f"{bag.stem if bag.is_file() else bag.name}.parquet"


def import_bag(bag: str | Path, out_dir: str | Path, topics: dict[str, str] | None = None,
               nominal: str = "cmd", max_gap_s: float = MAX_GAP_S, force: bool = False) -> dict[str, Any]:
    """Import one bag into `out_dir/<name>.parquet`; returns what was found and written."""
    if nominal not in NOMINAL_SOURCES:
        raise SimcarError(f"--nominal {nominal!r}: choose one of {', '.join(NOMINAL_SOURCES)}")
    if not (max_gap_s > PERIOD_S and math.isfinite(max_gap_s)):
        raise SimcarError(f"--max-gap {max_gap_s} s must be a finite number above the {PERIOD_S:g} s period")
    bag, out = Path(bag), output_path(Path(bag), Path(out_dir))
    if out.exists() and not force:
        raise SimcarError(f"{out} already exists; pass --force to replace it or choose another --out")
    t_start = time.perf_counter()
    contents = read_bag(bag, topics or parse_topic_map(None))
    clock0, columns, warnings = resample(contents, max_gap_s)
    sources = derive(columns, nominal)
    known = set(REQUIRED_COLUMNS + EXTRA_COLUMNS)
    columns = {k: v for k, v in columns.items() if k in known}
    missing = [c for c in REQUIRED_COLUMNS + EXTRA_COLUMNS if c not in columns]
    meta = {"simcar_version": __version__, "control_period_s": PERIOD_S, "status": "imported",
            "imported": {"kind": contents.kind, "path": str(bag), "clock_time_of_row0_s": clock0,
                         "topics": {r: {"topic": s.topic, "type": s.msgtype, "messages": int(len(s.t))}
                                    for r, s in contents.series.items()},
                         "topics_not_used": contents.other_topics, "derived": sources,
                         "nominal_source": nominal, "missing_columns": missing, "warnings": warnings}}
    write_log(out, columns, meta, required=IMPORT_REQUIRED)
    return {"bag": str(bag), "kind": contents.kind, "out": str(out), "rows": len(columns["t"]),
            "duration_s": float(columns["t"][-1]), "seconds": time.perf_counter() - t_start,
            "topics": {r: s.topic for r, s in contents.series.items()},
            "roles_missing": [r for r in ROLES if r not in contents.series],
            "missing_columns": missing, "nominal_source": nominal, "warnings": warnings}


def main(args) -> int:
    topics = parse_topic_map(args.topic)
    results = []
    for bag in args.bags:
        r = import_bag(bag, args.out, topics, args.nominal, args.max_gap, args.force)
        results.append(r)
        for w in r["warnings"]:
            print(f"simcar import: warning: {Path(bag).name}: {w}", file=sys.stderr)
        if not args.json:
            found = ", ".join(f"{role}={topic}" for role, topic in r["topics"].items())
            print(f"{r['kind']} {bag}: topics {found}; not found: {', '.join(r['roles_missing']) or 'none'}")
            print(f"  wrote {r['out']}: {r['rows']} rows at {1 / PERIOD_S:g} Hz ({r['duration_s']:.2f} s) "
                  f"in {r['seconds']:.2f} s; nominal command: {r['nominal_source']}")
            print(f"  not in a real log: {', '.join(r['missing_columns'])}")
    if args.json:
        print(dumps(results, digits=None))
    return 0
