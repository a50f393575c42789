"""Rendering benchmark (issue 5): frames per second of EGL and of the TinyRenderer
on a short real log (one 1280x720 panel, HUD and encoding included, setup
excluded), and the wall time of the target case: the 24 s DLC comparison, two
1280x720 panels at 20 fps, rendered and encoded (budget 60 s on 2 cores with
llvmpipe). The machine's load average is reported with it: on shared cores the
wall time says as much about the neighbours as about the renderer.

`make bench` calls `run()`; `python bench/render_bench.py` prints its JSON.
"""
from __future__ import annotations

import json
import os
import resource
import tempfile
from pathlib import Path

from simcar.config import SimConfig
from simcar.logs import read_log, write_log
from simcar.render.replay import render_logs
from simcar.render.replay_scene import egl_status
from simcar.sim import simulate
from simcar.plant.tracks import load_track

TARGET_SECONDS = 60.0


def _dlc_logs(folder: Path) -> tuple[Path, Path]:
    """Delayed (baseline) and ideal-actuator runs of the DLC, as logs."""
    track = load_track("dlc")
    cfg = SimConfig()
    paths = []
    for label, c in (("baseline", cfg), ("no delay", cfg.replace("actuator", ideal=True))):
        run = simulate(track, c, label=label)
        paths.append(write_log(folder / f"{label.replace(' ', '_')}.parquet", run.columns, run.meta))
    return paths[0], paths[1]


def _head(log_path: Path, seconds: float, out: Path) -> Path:
    """The first `seconds` of a log, as a new log."""
    log = read_log(log_path)
    n = int(seconds / log.sample_period_s) + 1
    return write_log(out, {k: v[:n] for k, v in log.columns.items()}, log.meta)


def renderer_fps(renderer: str, log_path: Path, out: Path, size: tuple[int, int] = (1280, 720)) -> float:
    """Frames per second of the frame loop (render + HUD + encode) for one panel with `renderer`."""
    result = render_logs([log_path], out, size=size, renderer=renderer, progress=False, force=True)
    return round(result["fps"], 2)


def _cpu_seconds() -> float:
    """CPU time of this process and its finished children (ffmpeg)."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def run() -> dict:
    """All rendering numbers, as a dict."""
    with tempfile.TemporaryDirectory(prefix="simcar-bench-") as tmp:
        folder = Path(tmp)
        baseline, ideal = _dlc_logs(folder)
        short = _head(baseline, 1.5, folder / "short.parquet")
        egl_ok, why = egl_status()
        result = {
            "cores": os.cpu_count(),
            "load_average_1min": round(os.getloadavg()[0], 2),
            "egl": egl_ok or why,
            "egl_fps_1280x720": renderer_fps("egl", short, folder / "egl.mp4") if egl_ok else None,
            "tiny_fps_1280x720": renderer_fps("tiny", short, folder / "tiny.mp4"),
        }
        cpu_before = _cpu_seconds()
        dlc = render_logs([baseline, ideal], folder / "dlc_compare.mp4", size=(1280, 720), fps=20,
                          renderer="auto", progress=False, force=True)
        result.update({
            "dlc_compare_frames": dlc["frames"],
            "dlc_compare_video_px": dlc["size"],
            "dlc_compare_renderer": dlc["renderer"],
            "dlc_compare_seconds": round(dlc["seconds"], 1),
            "dlc_compare_cpu_seconds": round(_cpu_seconds() - cpu_before, 1),
            "dlc_compare_fps": round(dlc["fps"], 2),
            "dlc_compare_target_seconds": TARGET_SECONDS,
            "dlc_compare_within_target": dlc["seconds"] <= TARGET_SECONDS,
        })
    return result


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
