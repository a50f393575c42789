"""Test tracks: centreline, arc length, heading, curvature, speed profile.

A track is a TOML file (the built-ins live in ``tracks/`` at the repository's top) or a plain CSV of
centreline waypoints with the header ``x,y,z,speed`` (metres, m/s; ``z``
optional). TOML tracks are built from segments:

```toml
[track]
name = "rfs_uturn"
road_width_m = 7.4        # paved width, centred on the path
speed_kmh = 30.0          # default target speed of every segment
start_heading_deg = 0.0
max_lateral_accel_m_s2 = 2.5   # the speed profile slows for curvature
crossfall = 0.025         # optional: the road's rise per metre to the left of the path (a banked road,
crowned = false           #   falling to the right), or with crowned = true from the path to both edges

[[segment]]
kind = "straight"          # straight: length_m, optional grade (rise/run), speed_kmh
length_m = 120.0
[[segment]]
kind = "arc"               # arc: radius_m, angle_deg (+ turns left), optional speed_kmh, grade,
                           # transition_m (length of the clothoid easing in and out at each end)
radius_m = 12.0
angle_deg = 180.0
[[segment]]
kind = "dlc"               # the double lane change of Falcone et al. (2007), x from 0 to length_m
length_m = 200.0
[[cones]]                   # optional rows of cones, offset to the left of the path
from_s_m = 0.0
to_s_m = 100.0
every_m = 5.0
offsets_m = [-1.6, 1.6]
```

Everything is resampled to an even spacing of ``SPACING_M`` along the path.
"""
from __future__ import annotations

import bisect
import csv
import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from simcar.errors import SimcarError
from simcar.plant import portable_math as pm
from simcar.plant.track_segments import segments_to_points
from simcar.resources import tracks_dir

SPACING_M = 0.25
MAX_CROSSFALL = 0.1
"""A road's crossfall at most (10 %: beyond a banked curve's of 6-8 %, AASHTO's superelevation limits)."""
CURVATURE_SMOOTHING_M = 1.0
TRACK_ROLES = ("training", "evaluation", "custom")


@dataclass(frozen=True)
class Track:
    """A centreline sampled every SPACING_M metres, with its speed profile."""

    name: str
    xyz: np.ndarray            # (N, 3) m
    speed_m_s: np.ndarray      # (N,) target speed
    road_width_m: float = 7.4
    cones_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    source: str = ""
    """The absolute path of the file the track was read from."""
    fingerprint: str = ""
    role: str = "custom"
    """`training` (the RFS roads: collection, tuning), `evaluation` (never used by a rule or
    for learning) or `custom` (a user's file)."""
    source_text: str = field(default="", repr=False)
    """The file's content: logs store it so that a run renders where the file is not."""
    crossfall: float = 0.0
    """The road surface's rise per metre across the path (0: flat across): + the road falls to the right
    (banked), or with `crowned` it falls by this much per metre from the path to both edges."""
    crowned: bool = False

    def surface_rise_m(self, lateral_m):
        """The road surface's height above the path's at `lateral_m` left of it (m; arrays too)."""
        return -self.crossfall * np.abs(lateral_m) if self.crowned else self.crossfall * np.asarray(lateral_m)

    @property
    def start_roll_rad(self) -> float:
        """The road's roll at the start under a car on the path (+ left side up): the bank's."""
        return 0.0 if self.crowned else math.atan(self.crossfall)

    def __post_init__(self) -> None:
        d = np.diff(self.xyz[:, :2], axis=0)
        seg = pm.hypot(d[:, 0], d[:, 1])
        object.__setattr__(self, "s_m", np.concatenate([[0.0], np.cumsum(seg)]))
        # tangent by central differences, curvature smoothed over CURVATURE_SMOOTHING_M
        heading = np.unwrap(pm.arctan2(np.gradient(self.xyz[:, 1], self.s_m), np.gradient(self.xyz[:, 0], self.s_m)))
        object.__setattr__(self, "heading_rad", heading)
        k = max(1, int(round(CURVATURE_SMOOTHING_M / SPACING_M)))
        dh = np.gradient(heading, self.s_m)
        padded = np.concatenate([np.full(k, dh[0]), dh, np.full(k, dh[-1])])
        object.__setattr__(self, "curvature_1_m", pm.moving_mean(padded, k)[k:-k])
        grade = np.gradient(self.xyz[:, 2], self.s_m)
        object.__setattr__(self, "grade", grade)
        # plain lists for the per-tick scalar look-ups (much faster than NumPy scalar indexing)
        object.__setattr__(self, "_x", self.xyz[:, 0].tolist())
        object.__setattr__(self, "_y", self.xyz[:, 1].tolist())
        object.__setattr__(self, "_s", self.s_m.tolist())
        object.__setattr__(self, "_heading", heading.tolist())

    s_m: np.ndarray = field(init=False, repr=False)
    heading_rad: np.ndarray = field(init=False, repr=False)
    curvature_1_m: np.ndarray = field(init=False, repr=False)
    grade: np.ndarray = field(init=False, repr=False)
    _x: list = field(init=False, repr=False, compare=False)
    _y: list = field(init=False, repr=False, compare=False)
    _s: list = field(init=False, repr=False, compare=False)
    _heading: list = field(init=False, repr=False, compare=False)

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    def index_at(self, s_m: float) -> int:
        """Index of the first sample at or beyond arc length s (clamped)."""
        return min(bisect.bisect_left(self._s, s_m), len(self._s) - 1)

    def interp(self, values: list[float], s_m: float) -> float:
        """Linear interpolation of per-sample `values` (a list) at arc length s (clamped)."""
        ss = self._s
        i = bisect.bisect_left(ss, s_m)
        if i <= 0:
            return values[0]
        if i >= len(ss):
            return values[-1]
        u = (s_m - ss[i - 1]) / (ss[i] - ss[i - 1])
        return values[i - 1] + u * (values[i] - values[i - 1])

    def point_at(self, s_m: float) -> np.ndarray:
        """The centreline point (x, y, z) at arc length s (clamped to the track)."""
        s = float(np.clip(s_m, 0.0, self.length_m))
        return np.array([np.interp(s, self.s_m, self.xyz[:, k]) for k in range(3)])

    def speed_at(self, s_m: float) -> float:
        return float(np.interp(s_m, self.s_m, self.speed_m_s))

    def heading_at(self, s_m: float) -> float:
        return float(np.interp(s_m, self.s_m, self.heading_rad))

    def project(self, x_m: float, y_m: float, s_hint_m: float | None = None,
                window_m: float = 8.0) -> tuple[float, float, float]:
        """Nearest point on the path: (s, signed lateral error, path heading).

        The lateral error is positive when (x, y) lies left of the path. With
        `s_hint_m` only a window around it is searched (fast, and never jumps to
        another leg of a U-turn).
        """
        xs, ys, n = self._x, self._y, len(self._s)
        if s_hint_m is None:
            i = int(np.argmin((self.xyz[:, 0] - x_m) ** 2 + (self.xyz[:, 1] - y_m) ** 2))
        else:
            # walk from the hint to the nearest sample, no further than window_m
            i = self.index_at(s_hint_m)
            lo = self.index_at(s_hint_m - window_m)
            hi = self.index_at(s_hint_m + window_m)
            best = (xs[i] - x_m) ** 2 + (ys[i] - y_m) ** 2
            for step in (1, -1):
                j = i + step
                while lo <= j <= hi:
                    d2 = (xs[j] - x_m) ** 2 + (ys[j] - y_m) ** 2
                    if d2 >= best:
                        break
                    best, i = d2, j
                    j += step
        # refine on the segment before or after the nearest sample
        result = None
        for a in (i - 1, i):
            if a < 0 or a + 1 >= n:
                continue
            x0, y0 = xs[a], ys[a]
            dx, dy = xs[a + 1] - x0, ys[a + 1] - y0
            seg2 = dx * dx + dy * dy
            u = min(max(((x_m - x0) * dx + (y_m - y0) * dy) / seg2, 0.0), 1.0)
            qx, qy = x0 + u * dx, y0 + u * dy
            dist2 = (x_m - qx) ** 2 + (y_m - qy) ** 2
            if result is None or dist2 < result[0]:
                cross = dx * (y_m - y0) - dy * (x_m - x0)
                heading = self._heading[a] + u * (self._heading[a + 1] - self._heading[a])
                result = (dist2, self._s[a] + u * math.sqrt(seg2), math.copysign(math.sqrt(dist2), cross), heading)
        assert result is not None
        return result[1], result[2], result[3]


def _fingerprint(xyz: np.ndarray, speed: np.ndarray, width: float, cross_section: tuple | None = None) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(np.round(xyz, 6)).tobytes())
    h.update(np.ascontiguousarray(np.round(speed, 6)).tobytes())
    h.update(repr(round(width, 6)).encode())
    if cross_section is not None:   # a road that is not flat across
        h.update(repr(cross_section).encode())
    return h.hexdigest()[:16]


def _resample(points: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.diff(points[:, :2], axis=0)
    s = np.concatenate([[0.0], np.cumsum(pm.hypot(d[:, 0], d[:, 1]))])
    n = max(2, int(round(s[-1] / SPACING_M)) + 1)
    s_new = np.linspace(0.0, s[-1], n)
    xyz = np.column_stack([np.interp(s_new, s, points[:, k]) for k in range(3)])
    return xyz, np.interp(s_new, s, speed)


def limit_speed_for_curvature(curvature_1_m: np.ndarray, speed: np.ndarray, max_lat_accel: float) -> np.ndarray:
    """`speed` (per SPACING_M sample) lowered where the curvature would need more than
    `max_lat_accel`, with 1.5 m/s^2 ramps before and after."""
    kappa = np.abs(curvature_1_m)
    # smooth curvature over ~5 m so the limit is not spiky at segment joints
    k = max(1, int(5.0 / SPACING_M))
    kappa = pm.moving_mean(kappa, k)
    v_max = np.sqrt(max_lat_accel / np.maximum(kappa, 1e-6))
    v = np.minimum(speed, v_max)
    # braking / acceleration limits of ~1.5 m/s^2 along the path (forward and backward passes)
    a = 1.5
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * a * SPACING_M))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * a * SPACING_M))
    return v


def _check_points(points: np.ndarray, speed: np.ndarray, where: str) -> None:
    if len(points) < 3:
        raise SimcarError(f"{where}: a track needs at least 3 centreline points, got {len(points)}")
    if not np.all(np.isfinite(points)) or not np.all(np.isfinite(speed)):
        raise SimcarError(f"{where}: centreline or speed holds NaN/inf; every value must be a finite number")
    step = np.hypot(*np.diff(points[:, :2], axis=0).T)
    if np.any(step < 1e-6):
        k = int(np.argmax(step < 1e-6)) + 1
        raise SimcarError(f"{where}: points {k} and {k + 1} are the same; remove duplicate waypoints")
    if np.any(speed <= 0):
        k = int(np.argmax(speed <= 0)) + 1
        raise SimcarError(f"{where}: speed at point {k} is {speed[k - 1]:g}; every target speed must be "
                          "positive (m/s), a car told to stop never finishes the track")
    if _self_crossing(points[:, :2]):
        raise SimcarError(f"{where}: the centreline crosses itself; a track must be a simple path")


def _self_crossing(xy: np.ndarray) -> bool:
    """True when two non-adjacent segments of the polyline intersect."""
    a, b = xy[:-1], xy[1:]
    n = len(a)
    if n < 3:
        return False
    # coarse grid cells keep this near-linear for long tracks
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    order = np.argsort(lo[:, 0])
    for idx in range(n):
        i = order[idx]
        for jdx in range(idx + 1, n):
            j = order[jdx]
            if lo[j, 0] > hi[i, 0]:
                break
            if abs(int(i) - int(j)) <= 1 or lo[j, 1] > hi[i, 1] or hi[j, 1] < lo[i, 1]:
                continue
            if _segments_intersect(a[i], b[i], a[j], b[j]):
                return True
    return False


def _segments_intersect(p1, p2, p3, p4) -> bool:
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    d1, d2 = orient(p3, p4, p1), orient(p3, p4, p2)
    d3, d4 = orient(p1, p2, p3), orient(p1, p2, p4)
    return (d1 * d2 < 0) and (d3 * d4 < 0)


def _cones(rows: list[dict], track: Track, where: str) -> np.ndarray:
    cones = []
    for row in rows:
        s0 = float(row.get("from_s_m", 0.0))
        s1 = float(row.get("to_s_m", track.length_m))
        every = float(row.get("every_m", 5.0))
        if every <= 0:
            raise SimcarError(f"{where}: cones every_m must be > 0")
        for s in np.arange(s0, min(s1, track.length_m) + 1e-9, every):
            p = track.point_at(s)
            h = track.heading_at(s)
            for off in row.get("offsets_m", [-1.6, 1.6]):
                cones.append((p[0] - math.sin(h) * off, p[1] + math.cos(h) * off))
    return np.array(cones, dtype=float).reshape(-1, 2)


TOML_KEYS = {
    "": {"track", "segment", "cones"},
    "track": {"name", "role", "road_width_m", "speed_kmh", "start_heading_deg", "max_lateral_accel_m_s2",
              "crossfall", "crowned"},
    "straight": {"kind", "length_m", "grade", "speed_kmh"},
    "arc": {"kind", "radius_m", "angle_deg", "transition_m", "grade", "speed_kmh"},
    "dlc": {"kind", "length_m", "speed_kmh"},
    "lane_change": {"kind", "offset_m", "length_m", "speed_kmh"},
    "sine": {"kind", "amplitude_m", "wavelength_m", "length_m", "speed_kmh"},
    "cones": {"from_s_m", "to_s_m", "every_m", "offsets_m"},
}
"""The keys a track TOML file may use: top level, [track], [[segment]] of each kind, [[cones]]."""


def _check_keys(data: dict, where: str) -> None:
    """Refuse misspelt keys (speed_kph, grade_pct, ...) instead of silently ignoring them."""
    tables = [("", "the file", data), ("track", "[track]", data.get("track", {}))]
    tables += [(s.get("kind"), f"[[segment]] {i + 1} ({s.get('kind')})", s)
               for i, s in enumerate(data.get("segment", [])) if isinstance(s, dict) and s.get("kind") in TOML_KEYS]
    tables += [("cones", f"[[cones]] {i + 1}", c) for i, c in enumerate(data.get("cones", [])) if isinstance(c, dict)]
    for kind, name, table in tables:
        unknown = sorted(set(table) - TOML_KEYS[kind]) if isinstance(table, dict) else []
        if unknown:
            raise SimcarError(f"{where}: {name} has unknown key(s) {', '.join(unknown)}; known: "
                              f"{', '.join(sorted(TOML_KEYS[kind]))}")


def _load_toml(path: Path) -> Track:
    where = f"track file {path}"
    try:
        text = path.read_text()
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SimcarError(f"{where} is not valid TOML ({exc}); fix the syntax") from None
    _check_keys(data, where)
    meta = data.get("track", {})
    segments = data.get("segment", [])
    if not segments:
        raise SimcarError(f"{where} has no [[segment]] tables; add at least one")
    speed_kmh = meta.get("speed_kmh", 30.0)
    if not isinstance(speed_kmh, (int, float)) or speed_kmh <= 0:
        raise SimcarError(f"{where}: [track] speed_kmh must be a positive number, got {speed_kmh!r}")
    pts, speed = segments_to_points(segments, math.radians(float(meta.get("start_heading_deg", 0.0))),
                                     float(speed_kmh) / 3.6, where)
    _check_points(pts, speed, where)
    xyz, v = _resample(pts, speed)
    v = limit_speed_for_curvature(Track("unlimited", xyz, v).curvature_1_m, v,
                                  float(meta.get("max_lateral_accel_m_s2", 2.5)))
    width = float(meta.get("road_width_m", 7.4))
    if width <= 2.0:
        raise SimcarError(f"{where}: road_width_m must be more than 2 m, got {width}")
    role = meta.get("role", "custom")
    if role not in TRACK_ROLES:
        raise SimcarError(f"{where}: [track] role must be one of {', '.join(TRACK_ROLES)}, got {role!r}")
    crossfall, crowned = meta.get("crossfall", 0.0), meta.get("crowned", False)
    if not isinstance(crossfall, (int, float)) or not -MAX_CROSSFALL <= crossfall <= MAX_CROSSFALL:
        raise SimcarError(f"{where}: [track] crossfall must be a number from {-MAX_CROSSFALL} to {MAX_CROSSFALL} "
                          f"(rise per metre), got {crossfall!r}")
    if not isinstance(crowned, bool):
        raise SimcarError(f"{where}: [track] crowned must be true or false, got {crowned!r}")
    fingerprint = _fingerprint(xyz, v, width) if not crossfall else _fingerprint(
        xyz, v, width, (float(crossfall), crowned))
    track = Track(str(meta.get("name", path.stem)), xyz, v, width, source=str(path.resolve()),
                  fingerprint=fingerprint, source_text=text, role=role, crossfall=float(crossfall),
                  crowned=crowned)
    cones = _cones(data.get("cones", []), track, where)
    object.__setattr__(track, "cones_xy", cones)
    return track


def _load_csv(path: Path) -> Track:
    where = f"track file {path}"
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            header = [h.strip() for h in (reader.fieldnames or [])]
            if not {"x", "y", "speed"} <= set(header):
                raise SimcarError(f"{where} needs a header x,y,z,speed (z optional), got {','.join(header) or 'none'}")
            rows = [{k.strip(): v for k, v in r.items() if k} for r in reader]
    except UnicodeDecodeError:
        raise SimcarError(f"{where} is not a text CSV file") from None
    try:
        pts = np.array([[float(r["x"]), float(r["y"]), float(r.get("z") or 0.0)] for r in rows], dtype=float)
        speed = np.array([float(r["speed"]) for r in rows], dtype=float)
    except (TypeError, ValueError) as exc:
        raise SimcarError(f"{where} has a value that is not a number ({exc}); every cell must be numeric") from None
    pts = pts.reshape(-1, 3)
    _check_points(pts, speed, where)
    xyz, v = _resample(pts, speed)
    return Track(path.stem, xyz, v, 7.4, source=str(path.resolve()), fingerprint=_fingerprint(xyz, v, 7.4),
                 source_text=path.read_text())


def builtin_names() -> list[str]:
    return sorted(p.stem for p in tracks_dir().glob("*.toml"))


def builtin_names_by_role(role: str) -> list[str]:
    """Built-in tracks of one role (`training` or `evaluation`)."""
    return [name for name in builtin_names() if load_track(name).role == role]


def load_track(name_or_path: str | Path) -> Track:
    """A built-in track by name (`dlc`, `rfs_uturn`, ...) or a .toml/.csv file."""
    text = str(name_or_path)
    path = Path(text)
    if not path.suffix:
        candidate = tracks_dir() / f"{text}.toml"
        if candidate.is_file():
            return _load_toml(candidate)
        raise SimcarError(f"unknown track {text!r}; built-in tracks: {', '.join(builtin_names())}, "
                          "or pass a .toml or .csv file")
    if not path.is_file():
        raise SimcarError(f"track file {path} does not exist; pass a built-in name ({', '.join(builtin_names())}) "
                          "or an existing file")
    if path.suffix.lower() == ".csv":
        return _load_csv(path)
    if path.suffix.lower() == ".toml":
        return _load_toml(path)
    raise SimcarError(f"track file {path} must end in .toml or .csv")
