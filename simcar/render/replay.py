"""`simcar render`: logged runs replayed as a browser-playable MP4.

The scene is rebuilt from each log's metadata (track, road, markings,
cones, car) and the logged poses are replayed in a PyBullet DIRECT client,
so a video never needs the physics again. Layouts: side by side (one panel
per log, time-synchronised; a finished run holds its last frame) and
overlay (all cars in one scene, each its own colour, the reference path on
the road). Ghost runs are drawn semi-transparent in every panel and have no
panel of their own. Every panel has a HUD; under the panels a strip chart
shows each run's lateral error with a cursor at the current time.

`render_logs` is the entry point that `drive --video`, `compare --video`
and the demo call.
"""
from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from tqdm import tqdm

from simcar.render.camera import CAMERAS, Shots, rig, view_matrix
from simcar.errors import SimcarError
from simcar.render.hud import Hud, HudCar, StripChart, chart_height_px
from simcar.logs import REQUIRED_COLUMNS, Log, check_finite, read_log, true_column
from simcar.render.replay_scene import ReplayScene, egl_status
from simcar.plant.tracks import Track, load_track
from simcar.render.video_writer import H264Writer
from simcar.output.run_styles import run_name, run_rgb

LAYOUTS = ("side-by-side", "overlay")
RENDERER_CHOICES = ("auto", "egl", "tiny")
GHOST_RGB = (225, 225, 235)
GHOST_ALPHA = 0.35
MIN_SIDE_PX, MAX_WIDTH_PX, MAX_HEIGHT_PX = 64, 3840, 2160
MAX_FRAME_WIDTH_PX = 8192
"""H.264 (level 6.2) tops out near 8192 pixels wide: the limit for all panels together."""
MAX_FPS = 120
REPLAY_COLUMNS = REQUIRED_COLUMNS + ("steer_angle_fl", "steer_angle_fr", "wheel_angle_fl", "wheel_angle_fr",
                                     "wheel_angle_rl", "wheel_angle_rr", "speed")
POSE_COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw", "yaw") + REPLAY_COLUMNS[-7:]


@dataclass
class Run:
    """One replayed log: what it shows and its signals sampled at the video's frame times."""

    index: int
    """The run's car in the scene."""
    label: str
    rgb: tuple[int, int, int]
    ghost: bool
    log: Log
    frames: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        t = self.log["t"]
        return float(t[-1] - t[0])


def parse_size(text: str) -> tuple[int, int]:
    """'1280x720' -> (1280, 720), checked for H.264 (even) and sanity."""
    parts = str(text).lower().replace("×", "x").split("x")
    try:
        width, height = (int(v) for v in parts)
    except ValueError:
        raise SimcarError(f"--size {text!r} must look like WIDTHxHEIGHT, e.g. 1280x720") from None
    check_size((width, height))
    return width, height


def check_size(size: tuple[int, int]) -> None:
    width, height = size
    if not (MIN_SIDE_PX <= width <= MAX_WIDTH_PX and MIN_SIDE_PX <= height <= MAX_HEIGHT_PX):
        raise SimcarError(f"panel size {width}x{height} is out of range: width {MIN_SIDE_PX}..{MAX_WIDTH_PX}, "
                          f"height {MIN_SIDE_PX}..{MAX_HEIGHT_PX} pixels")
    if width % 2 or height % 2:
        raise SimcarError(f"panel size {width}x{height} has an odd side; H.264 needs even dimensions, "
                          f"e.g. {width + width % 2}x{height + height % 2}")


def _check_output(path: Path, force: bool) -> None:
    """Refuse an output that cannot be written, before anything is rendered."""
    if path.suffix.lower() != ".mp4":
        raise SimcarError(f"output {path} must end in .mp4")
    if path.is_dir():
        raise SimcarError(f"output {path} is a folder; give a file name ending in .mp4")
    if path.exists() and not force:
        raise SimcarError(f"{path} exists; pass --force to overwrite it")
    folder = path.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise SimcarError(f"cannot write to folder {folder}; choose a writable --out")


def _track_from_text(name: str, text: str) -> Track:
    """A track rebuilt from the file content a log stores (written to a temporary file of its name)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / Path(name).name
        path.write_text(text)
        return load_track(path)


def track_of_log(log: Log, cache: dict[str, Track], override: Track | None = None) -> Track:
    """The log's track: `override` (--track), else the file content the log stores, else its source file,
    else the built-in of its name; the first whose fingerprint matches the log's."""
    meta = log.meta
    name, source, fingerprint = meta.get("track"), meta.get("track_source"), meta.get("track_fingerprint")
    if not (name or source) or not fingerprint:
        raise SimcarError(f"log {log.path} has no track name and fingerprint in its metadata; "
                          "render logs written by simcar drive, compare or collect")
    if override is not None:
        if override.fingerprint != fingerprint:
            raise SimcarError(f"--track {override.source} is not the track log {log.path} was driven on "
                              f"(fingerprint {override.fingerprint}, the log has {fingerprint}); pass that track file")
        return override
    if fingerprint not in cache:
        loaders = []
        if meta.get("track_file_text"):
            loaders.append(lambda: _track_from_text(source or f"{name}.toml", meta["track_file_text"]))
        if source and Path(source).is_file():
            loaders.append(lambda: load_track(source))
        if name and not Path(str(name)).suffix:
            loaders.append(lambda: load_track(name))
        for load in loaders:
            try:
                track = load()
            except SimcarError:
                continue
            if track.fingerprint == fingerprint:
                cache[fingerprint] = track
                break
        else:
            raise SimcarError(f"log {log.path} is from another version of track {name!r} ({source}) or one not "
                              f"found here (fingerprint {fingerprint}); pass the track file it was driven on with "
                              "--track FILE")
    return cache[fingerprint]


def _load_runs(log_paths: Sequence[str | Path], labels: Sequence[str] | None,
               ghost_paths: Sequence[str | Path], track_override: Track | None = None) -> tuple[Track, list[Run]]:
    if not log_paths:
        raise SimcarError("no logs to render; pass at least one .parquet log")
    if labels is not None and len(labels) != len(log_paths):
        raise SimcarError(f"{len(labels)} label(s) for {len(log_paths)} log(s); give one label per log")
    cache: dict[str, Track] = {}
    runs: list[Run] = []
    track = None
    for k, path in enumerate([*log_paths, *ghost_paths]):
        log = read_log(path, required=REPLAY_COLUMNS)
        check_finite(log, POSE_COLUMNS)
        this = track_of_log(log, cache, track_override)
        if track is not None and this.fingerprint != track.fingerprint:
            raise SimcarError(f"log {path} is on track {this.name!r} and {log_paths[0]} on {track.name!r}; "
                              "render logs of one track together")
        track = this
        ghost = k >= len(log_paths)
        label = labels[k] if labels is not None and not ghost else str(log.meta.get("label") or Path(path).stem)
        rgb = GHOST_RGB if ghost else run_rgb(run_name(log.meta), k)   # a comparison run's own colour
        runs.append(Run(k, label + (" (ghost)" if ghost else ""), rgb, ghost, log))
    return track, runs


def _continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """Flip signs so that neighbouring quaternions lie in the same hemisphere (for interpolation)."""
    flips = np.concatenate([[1.0], np.sign(np.einsum("ij,ij->i", q[1:], q[:-1]))])
    flips[flips == 0] = 1.0
    return q * np.cumprod(flips)[:, None]


def _sample(run: Run, times_s: np.ndarray) -> None:
    """Fill `run.frames` with the log interpolated at the frame times (held at its last value after its end)."""
    log = run.log
    t = log["t"] - log["t"][0]

    def at(values: np.ndarray) -> np.ndarray:
        return np.interp(times_s, t, values)

    q = _continuous_quaternions(np.column_stack([log[c] for c in ("qx", "qy", "qz", "qw")]))
    q = np.column_stack([at(q[:, i]) for i in range(4)])
    run.frames = {
        "xyz": np.column_stack([at(true_column(log.columns, c)) for c in ("x", "y", "z")]),
        "quat": q / np.linalg.norm(q, axis=1, keepdims=True),
        "yaw": at(np.unwrap(true_column(log.columns, "yaw"))),
        "steer": np.column_stack([at(log[c]) for c in ("steer_angle_fl", "steer_angle_fr")]),
        "spin": np.column_stack([at(log[c]) for c in ("wheel_angle_fl", "wheel_angle_fr",
                                                       "wheel_angle_rl", "wheel_angle_rr")]),
        "speed": at(log["speed"]),
        "swa_cmd": at(log["steering_wheel_angle_cmd"]),
        "swa": at(log["steering_wheel_angle"]),
        "lateral_error": at(true_column(log.columns, "lateral_error")),
    }


def _followed(runs: list[Run]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean position, heading and speed of the runs (what an overlay camera follows)."""
    xyz = np.mean([r.frames["xyz"] for r in runs], axis=0)
    yaw = np.arctan2(np.mean([np.sin(r.frames["yaw"]) for r in runs], axis=0),
                     np.mean([np.cos(r.frames["yaw"]) for r in runs], axis=0))
    return xyz, yaw, np.mean([r.frames["speed"] for r in runs], axis=0)


def _resolve_renderer(renderer: str) -> str:
    if renderer == "tiny":
        return "tiny"
    ok, why = egl_status()
    if ok:
        return "egl"
    if renderer == "egl":
        raise SimcarError(f"EGL cannot start on this machine ({why}); use --renderer tiny or auto")
    print(f"simcar render: warning: EGL unavailable ({why}); rendering with the slower TinyRenderer",
          file=sys.stderr)
    return "tiny"


def render_logs(log_paths: Sequence[str | Path], output_path: str | Path, layout: str = "side-by-side",
                camera: str = "chase", size: tuple[int, int] | str = (1280, 720), fps: float = 20,
                labels: Sequence[str] | None = None, ghost_paths: Sequence[str | Path] = (),
                progress: bool = True, force: bool = False, renderer: str = "auto",
                track: str | Path | None = None) -> dict[str, Any]:
    """Render logs to an H.264 MP4.

    Returns output, frames, seconds (all of it), setup_seconds (before the
    first frame), fps (frames per second of the frame loop, encoding included),
    renderer ('egl' or 'tiny'), size (the video's [width, height]) and duration_s.

    `size` is one panel's (width, height); side by side, the video is as wide
    as all panels together, plus a strip chart below. `renderer` is 'auto'
    (EGL, else the TinyRenderer with a warning), 'egl' or 'tiny'. `track` names the track file the
    logs were driven on (default: the track each log stores).
    """
    started = time.perf_counter()
    if layout not in LAYOUTS:
        raise SimcarError(f"unknown layout {layout!r}; choose one of {', '.join(LAYOUTS)}")
    if camera not in CAMERAS:
        raise SimcarError(f"unknown camera {camera!r}; choose one of {', '.join(CAMERAS)}")
    if isinstance(size, str):
        size = parse_size(size)
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise SimcarError(f"size {size!r} must be (width, height) in pixels, e.g. (1280, 720)") from None
    check_size((width, height))
    if not (isinstance(fps, (int, float)) and 1 <= fps <= MAX_FPS):
        raise SimcarError(f"fps {fps!r} must be a number from 1 to {MAX_FPS}")
    if renderer not in RENDERER_CHOICES:
        raise SimcarError(f"unknown renderer {renderer!r}; choose one of {', '.join(RENDERER_CHOICES)}")
    output = Path(output_path)
    _check_output(output, force)
    track, runs = _load_runs(log_paths, labels, ghost_paths, None if track is None else load_track(track))
    main_runs = [r for r in runs if not r.ghost]
    panels = len(main_runs) if layout == "side-by-side" else 1
    frame_w, chart_h = panels * width, chart_height_px(height)
    if frame_w > MAX_FRAME_WIDTH_PX:
        raise SimcarError(f"{panels} panels of {width} px make a {frame_w} px wide video, more than H.264's "
                          f"{MAX_FRAME_WIDTH_PX}; pass a smaller --size or use --layout overlay")
    duration = max(r.duration_s for r in main_runs)
    n_frames = int(math.floor(duration * fps + 1e-9)) + 1
    times = np.arange(n_frames) / fps
    for r in runs:
        _sample(r, times)
    dt = 1.0 / fps
    if layout == "side-by-side":
        shots = [rig(camera, r.frames["xyz"], r.frames["yaw"], r.frames["speed"], dt) for r in main_runs]
    else:
        shots = [rig(camera, *_followed(main_runs), dt)]
    chart = StripChart(frame_w, chart_h, duration,
                       [(r.log["t"] - r.log["t"][0], true_column(r.log.columns, "lateral_error"), r.rgb, r.label,
                         r.ghost) for r in runs])
    hud = Hud(height)
    used = _resolve_renderer(renderer)
    output.parent.mkdir(parents=True, exist_ok=True)
    scene = ReplayScene(track, [np.array(r.rgb) / 255 for r in runs],
                        [GHOST_ALPHA if r.ghost else 1.0 for r in runs], used, reference_path=layout == "overlay")
    try:
        if scene.renderer != used:
            print("simcar render: warning: the eglRenderer plugin did not load; rendering with the slower "
                  "TinyRenderer", file=sys.stderr)
        frame = np.zeros((height + chart_h, frame_w, 3), np.uint8)
        panel_views = [frame[:height, i * width:(i + 1) * width] for i in range(panels)]
        bar = tqdm(total=n_frames, unit="frame", desc=f"render {output.name}", disable=not progress,
                   mininterval=0.5, dynamic_ncols=True)
        loop_started = time.perf_counter()
        with H264Writer(output, (frame_w, height + chart_h), fps) as video, bar:
            for k in range(n_frames):
                _draw_frame(k, times[k], scene, runs, main_runs, shots, panel_views, hud, layout)
                chart.draw(frame[height:], times[k],
                           [(r.frames["lateral_error"][k], r.rgb) for r in runs])
                video.write(frame)
                bar.update()
    finally:
        scene.close()
    now = time.perf_counter()
    return {"output": str(output), "frames": n_frames, "seconds": now - started,
            "setup_seconds": loop_started - started, "fps": n_frames / (now - loop_started),
            "renderer": scene.renderer, "size": [frame_w, height + chart_h], "duration_s": n_frames / fps}


def _hud_car(run: Run, k: int, t_s: float) -> HudCar:
    f = run.frames
    ended = t_s > run.duration_s + 1e-9
    note = str(run.log.meta.get("status") or "finished") if ended else ""
    return HudCar(run.label, run.rgb, f["speed"][k], f["swa_cmd"][k], f["swa"][k], f["lateral_error"][k], note)


def _place(scene: ReplayScene, run: Run, k: int) -> None:
    f = run.frames
    scene.place(run.index, f["xyz"][k], f["quat"][k], f["steer"][k], f["spin"][k])


def _draw_frame(k: int, t_s: float, scene: ReplayScene, runs: list[Run], main_runs: list[Run], shots: list[Shots],
                panel_views: list[np.ndarray], hud: Hud, layout: str) -> None:
    """Place the cars for frame k and render every panel with its HUD."""
    for r in runs:
        if r.ghost or layout == "overlay":
            _place(scene, r, k)
    for i, panel in enumerate(panel_views):
        if layout == "side-by-side":
            for r in main_runs:
                if r is main_runs[i]:
                    _place(scene, r, k)
                else:
                    scene.park(r.index)
            cars = [_hud_car(main_runs[i], k, t_s)]
        else:
            cars = [_hud_car(r, k, t_s) for r in runs]
        s = shots[i]
        scene.render_into(panel, view_matrix(s.eye_m[k], s.target_m[k], s.up), s.fov_deg, s.near_m, s.eye_m[k, 2])
        hud.draw(panel, t_s, cars)


def main(args) -> int:
    """The `simcar render` sub-command."""
    labels = [s.strip() for s in args.labels.split(",")] if args.labels else None
    result = render_logs(args.logs, args.out, layout=args.layout, camera=args.camera,
                         size=parse_size(args.size), fps=args.fps, labels=labels, force=args.force,
                         renderer=args.renderer, track=args.track)
    print(f"wrote {result['output']}: {result['frames']} frames {result['size'][0]}x{result['size'][1]} "
          f"in {result['seconds']:.1f} s ({result['fps']:.1f} frames/s, {result['renderer']})")
    return 0
