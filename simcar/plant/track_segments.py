"""Track segments: the pieces a TOML track is built from, as centreline points.

Kinds (lengths in m, angles in degrees, speeds in km/h, grade as rise/run):
- `straight`: length_m, optional grade.
- `arc`: radius_m, angle_deg (+ turns left), optional transition_m (clothoids in and out), grade.
- `dlc`: the double lane change of Falcone et al. (2007) over x in [0, length_m].
- `lane_change`: offset_m (+ left) reached over length_m along a half cosine,
  y = offset/2 (1 - cos(pi x / length)); curvature peaks at offset/2 (pi/length)^2.
- `sine`: a slalom, y = amplitude_m sin(2 pi x / wavelength_m) over length_m.
Every segment may set speed_kmh. Points are generated every GENERATION_SPACING_M.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from simcar.errors import SimcarError
from simcar.plant import portable_math as pm

GENERATION_SPACING_M = 0.25 / 8
"""Segments are generated this finely, then resampled to the track spacing (no chord beat)."""
LATERAL_KINDS = ("dlc", "lane_change", "sine")
"""Segments given as a lateral offset y(x) from the heading they start on."""


def dlc_lateral_m(x_m: np.ndarray | float) -> np.ndarray:
    """The double-lane-change reference y(x) of Falcone et al. 2007 (docs/design.md lists the references)."""
    x = np.asarray(x_m, dtype=float)
    z1 = 2.4 / 25.0 * (x - 27.19) - 1.2
    z2 = 2.4 / 21.95 * (x - 56.46) - 1.2
    return 4.05 / 2.0 * (1 + pm.tanh(z1)) - 5.7 / 2.0 * (1 + pm.tanh(z2))


def _lateral_profile(kind: str, seg: dict, length: float, where: str, i: int) -> Callable[[np.ndarray], np.ndarray]:
    """y(x) in m of a lateral-offset segment, x in m from its start."""
    if kind == "dlc":
        return dlc_lateral_m
    if kind == "lane_change":
        offset = seg.get("offset_m")
        if not isinstance(offset, (int, float)) or offset == 0 or not math.isfinite(offset):
            raise SimcarError(f"{where}: segment {i + 1} (lane_change) needs a non-zero offset_m")
        return lambda xs: 0.5 * float(offset) * (1.0 - pm.cos(np.pi * np.minimum(xs, length) / length))
    amplitude = _positive(seg, "amplitude_m", where, i)
    wavelength = _positive(seg, "wavelength_m", where, i)
    return lambda xs: amplitude * pm.sin(2.0 * np.pi * xs / wavelength)


def segments_to_points(segments: list[dict], start_heading: float, default_speed: float,
                        where: str) -> tuple[np.ndarray, np.ndarray]:
    x, y, z, h = 0.0, 0.0, 0.0, start_heading
    pts = [(x, y, z)]
    speeds = [default_speed]
    for i, seg in enumerate(segments):
        kind = seg.get("kind")
        v = float(seg.get("speed_kmh", default_speed * 3.6)) / 3.6
        grade = float(seg.get("grade", 0.0))
        if kind == "straight":
            length = _positive(seg, "length_m", where, i)
            n = max(1, int(math.ceil(length / GENERATION_SPACING_M)))
            for k in range(1, n + 1):
                u = length * k / n
                pts.append((x + u * math.cos(h), y + u * math.sin(h), z + grade * u))
                speeds.append(v)
            x, y, z = pts[-1]
        elif kind == "arc":
            radius = _positive(seg, "radius_m", where, i)
            angle = math.radians(float(seg.get("angle_deg", 0.0)))
            if angle == 0:
                raise SimcarError(f"{where}: segment {i + 1} (arc) needs a non-zero angle_deg")
            transition = float(seg.get("transition_m", 0.0))
            kappa_max = math.copysign(1.0 / radius, angle)
            constant = abs(angle) * radius - transition
            if transition < 0 or constant < 0:
                raise SimcarError(f"{where}: segment {i + 1} (arc) transition_m must be between 0 and "
                                  f"{abs(angle) * radius:.1f} m (the arc's length)")
            # curvature ramps linearly over a clothoid of transition_m at each end, constant in
            # between; the ramps add transition_m to the length and keep the turn angle
            length = constant + 2 * transition
            n = max(2, int(math.ceil(length / GENERATION_SPACING_M)))
            ds = length / n
            for k in range(1, n + 1):
                u = (k - 0.5) * ds
                ramp = min(1.0, u / transition, (length - u) / transition) if transition > 0 else 1.0
                h += kappa_max * ramp * ds
                x, y = x + ds * math.cos(h), y + ds * math.sin(h)
                z += grade * ds
                pts.append((x, y, z))
                speeds.append(v)
        elif kind in LATERAL_KINDS:
            length = _positive(seg, "length_m", where, i)
            xs = np.arange(GENERATION_SPACING_M, length + 1e-9, GENERATION_SPACING_M)
            profile = _lateral_profile(kind, seg, length, where, i)
            ys = profile(xs)
            # a profile's own offset at x = 0 (the DLC formula's 1.6 mm) is kept: the path is y(x) exactly
            c, s_ = math.cos(h), math.sin(h)
            y0 = float(profile(np.array([0.0]))[0])
            pts[-1] = (x - s_ * y0, y + c * y0, z)
            for xi, yi in zip(xs, ys):
                pts.append((x + c * xi - s_ * yi, y + s_ * xi + c * yi, z))
                speeds.append(v)
            x, y, z = pts[-1]
            end = np.array(pts[-1]) - np.array(pts[-2])
            h = math.atan2(end[1], end[0])
        else:
            raise SimcarError(f"{where}: segment {i + 1} has unknown kind {kind!r}; use straight, arc, dlc, lane_change or sine")
    pts_arr = np.array(pts, dtype=float)
    # smooth the height profile over ~12 m so grade changes are vertical curves, not kinks
    if np.ptp(pts_arr[:, 2]) > 0:
        k = int(12.0 / GENERATION_SPACING_M)
        zpad = np.concatenate([np.full(k, pts_arr[0, 2]), pts_arr[:, 2], np.full(k, pts_arr[-1, 2])])
        pts_arr[:, 2] = pm.moving_mean(zpad, k)[k:-k]
    return pts_arr, np.array(speeds)


def _positive(seg: dict, key: str, where: str, i: int) -> float:
    value = seg.get(key)
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise SimcarError(f"{where}: segment {i + 1} needs a positive number {key}, got {value!r}")
    return float(value)
