"""`simcar export LOG... --mcap OUT.mcap`: logs as an MCAP file that Foxglove opens natively.

Each run gets its own topics under its label (log time = the log's `t`, in ns):

| topic | schema | messages |
|---|---|---|
| `/<label>/tf` | foxglove.FrameTransforms: `world` -> `<label>/base_link` (x, y, z, qx..qw) | one per tick |
| `/<label>/signals` | `simcar.Signals` (JSON): every logged column, SI units (NaN as null) | one per tick |
| `/<label>/driven_path` | foxglove.PosesInFrame: the whole driven path in `world` | one, at t = 0 |
| `/<label>/scene` | foxglove.SceneUpdate: reference path, cones, the car's box on `<label>/base_link` (the body's extent in the URDF, in the run's colour) and its label above it | one, at t = 0 |

`base_link` is the rear axle's centre at wheel-centre height (the URDF's, as in the logs' x, y, z); each
run's car is drawn in its colour of simcar.output.run_styles and labelled with its name.

Written with foxglove-sdk (its own Context, so nothing else is recorded) to a temporary
file that is renamed; needs the 'mcap' extra.
"""
from __future__ import annotations

import functools
import json
import math
import re
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from simcar.errors import SimcarError
from simcar.logs import Log, read_log
from simcar.output.atomic import atomic_write
from simcar.plant.road import CONE_BASE_RADIUS_M, CONE_HEIGHT_M, CONE_RGBA
from simcar.plant.tracks import Track
from simcar.render.replay import track_of_log
from simcar.output.run_styles import RUN_LABELS, run_name, run_rgb

SCHEMA_NAME = "simcar.Signals"


def _import():
    try:
        import foxglove
        from foxglove import channels, messages
    except ImportError:
        raise SimcarError("MCAP export needs the 'mcap' extra: pip install 'simcar[mcap]'") from None
    return foxglove, channels, messages


def topic_label(label: str) -> str:
    """A label as a topic segment: lower case, [a-z0-9_] only."""
    return re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_") or "run"


def _labels(logs: Sequence[Log], labels: Sequence[str] | None) -> list[str]:
    if labels is not None and len(labels) != len(logs):
        raise SimcarError(f"{len(labels)} label(s) for {len(logs)} log(s); give one label per log")
    raw = labels or [str(log.meta.get("compare_run") or log.meta.get("label") or log.path.stem) for log in logs]
    out: list[str] = []
    for name in map(topic_label, raw):
        unique, k = name, 2
        while unique in out:
            unique, k = f"{name}_{k}", k + 1
        out.append(unique)
    return out


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _stamp(m, t_s: float):
    ns = _ns(t_s)
    return m.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


@functools.lru_cache(maxsize=4)
def car_box_m(urdf: Path | None = None) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(centre, size) in m, in `base_link`, of the box around the body's visual boxes in the car's URDF."""
    import xml.etree.ElementTree as ET
    from simcar.resources import urdf_file
    link = ET.parse(urdf or urdf_file()).getroot().find("link[@name='base_link']")
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for visual in link.findall("visual"):
        box = visual.find("geometry/box")
        if box is None:
            continue
        origin = visual.find("origin")
        centre = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()])
        half = np.array([float(v) for v in box.get("size").split()]) / 2
        lo, hi = np.minimum(lo, centre - half), np.maximum(hi, centre + half)
    return tuple(float(v) for v in (lo + hi) / 2), tuple(float(v) for v in hi - lo)


def _scene(m, track: Track, label: str, rgb: tuple[int, int, int], text: str):
    """Reference path, cones and the car's box and label (frame-locked to the car) as one SceneUpdate."""
    identity = m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    ref = m.LinePrimitive(type=m.LinePrimitiveLineType.LineStrip, thickness=0.15, scale_invariant=False,
                          points=[m.Point3(x=float(x), y=float(y), z=float(z) + 0.05) for x, y, z in track.xyz],
                          color=m.Color(r=0.96, g=0.80, b=0.15, a=1.0),
                          pose=m.Pose(position=m.Vector3(x=0.0, y=0.0, z=0.0), orientation=identity))
    r, g, b, a = CONE_RGBA
    cones = [m.CylinderPrimitive(pose=m.Pose(position=m.Vector3(x=float(x), y=float(y), z=CONE_HEIGHT_M / 2),
                                             orientation=identity),
                                 size=m.Vector3(x=2 * CONE_BASE_RADIUS_M, y=2 * CONE_BASE_RADIUS_M, z=CONE_HEIGHT_M),
                                 bottom_scale=1.0, top_scale=0.0, color=m.Color(r=r, g=g, b=b, a=a))
             for x, y in track.cones_xy]
    (cx, cy, cz), (length, width, height) = car_box_m()
    r, g, b = (c / 255 for c in rgb)
    car = m.CubePrimitive(pose=m.Pose(position=m.Vector3(x=cx, y=cy, z=cz), orientation=identity),
                          size=m.Vector3(x=length, y=width, z=height), color=m.Color(r=r, g=g, b=b, a=0.8))
    name = m.TextPrimitive(pose=m.Pose(position=m.Vector3(x=cx, y=cy, z=cz + height / 2 + 0.6), orientation=identity),
                           billboard=True, font_size=14.0, scale_invariant=True, color=m.Color(r=r, g=g, b=b, a=1.0),
                           text=text)
    stamp = _stamp(m, 0.0)
    return m.SceneUpdate(entities=[
        m.SceneEntity(timestamp=stamp, frame_id="world", id="reference_path", lines=[ref]),
        m.SceneEntity(timestamp=stamp, frame_id="world", id="cones", cylinders=cones),
        m.SceneEntity(timestamp=stamp, frame_id=f"{label}/base_link", id=f"{label}_car", frame_locked=True,
                      cubes=[car], texts=[name]),
    ])


def _signals_schema(columns: Sequence[str]) -> bytes:
    return json.dumps({"title": SCHEMA_NAME, "type": "object", "description": "simcar log row (SI units, rad)",
                       "properties": {c: {"type": ["number", "null"]} for c in columns}}).encode()


def _write_run(fox, ch, m, ctx, log: Log, label: str, track: Track, index: int) -> dict[str, int]:
    c = log.columns
    t = c["t"]
    tf = ch.FrameTransformsChannel(f"/{label}/tf", context=ctx)
    names = list(c)
    signals = fox.Channel(f"/{label}/signals", context=ctx, message_encoding="json",
                          schema=fox.Schema(name=SCHEMA_NAME, encoding="jsonschema", data=_signals_schema(names)))
    path = ch.PosesInFrameChannel(f"/{label}/driven_path", context=ctx)
    scene = ch.SceneUpdateChannel(f"/{label}/scene", context=ctx)
    name = run_name(log.meta)
    scene.log(_scene(m, track, label, run_rgb(name, index), RUN_LABELS.get(name, label)), log_time=0)
    xyz = np.column_stack([c["x"], c["y"], c["z"]]).tolist()
    quat = np.column_stack([c["qx"], c["qy"], c["qz"], c["qw"]]).tolist()
    path.log(m.PosesInFrame(timestamp=_stamp(m, 0.0), frame_id="world", poses=[
        m.Pose(position=m.Vector3(x=x, y=y, z=z), orientation=m.Quaternion(x=qx, y=qy, z=qz, w=qw))
        for (x, y, z), (qx, qy, qz, qw) in zip(xyz, quat)]), log_time=0)
    rows = np.column_stack([c[n] for n in names]).tolist()
    for k, row in enumerate(rows):
        ns = _ns(t[k])
        (x, y, z), (qx, qy, qz, qw) = xyz[k], quat[k]
        tf.log(m.FrameTransforms(transforms=[m.FrameTransform(
            timestamp=_stamp(m, t[k]), parent_frame_id="world", child_frame_id=f"{label}/base_link",
            translation=m.Vector3(x=x, y=y, z=z), rotation=m.Quaternion(x=qx, y=qy, z=qz, w=qw))]), log_time=ns)
        signals.log(json.dumps({n: (v if math.isfinite(v) else None) for n, v in zip(names, row)}).encode(),
                    log_time=ns)
    n = len(rows)
    return {f"/{label}/tf": n, f"/{label}/signals": n, f"/{label}/driven_path": 1, f"/{label}/scene": 1}


def export_mcap(log_paths: Sequence[str | Path], out: str | Path, labels: Sequence[str] | None = None,
                force: bool = False) -> dict[str, int]:
    """Write the logs into one MCAP file at `out`; returns {topic: message count}."""
    fox, ch, m = _import()
    out = Path(out)
    if out.suffix.lower() != ".mcap":
        raise SimcarError(f"--mcap {out} must end in .mcap")
    if out.exists() and not force:
        raise SimcarError(f"{out} exists; pass --force to overwrite it")
    if not log_paths:
        raise SimcarError("no logs to export; pass at least one .parquet log")
    logs = [read_log(p) for p in log_paths]
    names = _labels(logs, labels)
    cache: dict[str, Track] = {}
    tracks = [track_of_log(log, cache) for log in logs]
    counts: dict[str, int] = {}

    def write(tmp: Path) -> None:
        ctx = fox.Context()
        with fox.open_mcap(tmp, allow_overwrite=True, context=ctx):
            for k, (log, label, track) in enumerate(zip(logs, names, tracks)):
                counts.update(_write_run(fox, ch, m, ctx, log, label, track, k))

    atomic_write(out, write)
    return counts


def main(args: Any) -> int:
    """`simcar export`."""
    from simcar.logs import find_logs

    labels = [s.strip() for s in args.labels.split(",")] if args.labels else None
    counts = export_mcap(find_logs(args.logs), args.mcap, labels, args.force)
    print(format_counts(counts))
    print(f"wrote {args.mcap}; open it in Foxglove (File > Open local file)", file=sys.stderr)
    return 0


def format_counts(counts: dict[str, int]) -> str:
    """The topics and their message counts as a Markdown table."""
    return "\n".join(["| topic | messages |", "|---|---|"] + [f"| `{t}` | {n} |" for t, n in counts.items()])
