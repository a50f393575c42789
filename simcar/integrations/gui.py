"""`--gui` on drive and compare: watch the run live in PyBullet's own window.

The car drives the same physics as in DIRECT mode (the road's pictures are visual-only
bodies), paced so that simulated time runs `realtime` x the wall clock. Each control tick
(20 Hz) the chase camera follows the car, the driven path is drawn behind it, and three debug
texts above it show the speed (km/h), lateral error (m) and steering command vs measured
steering-wheel angle (rad). The reference path and cones are in the scene from the start.
`screenshot` saves what the window shows (PNG: the scene with its trail and texts), read back from
the X server's framebuffer (PIL's ImageGrab; the window at the screen's top-left corner, where it
opens under xvfb-run), when each run ends and, with `screenshot_every_s`, every that many simulated
seconds. PyBullet's window renders in its own thread; when rendering is slower than `realtime` asks,
the run says so in one line at its end.
"""
from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import pybullet as p

from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.road import add_reference_path
from simcar.plant.tracks import Track
from simcar.output.run_styles import run_rgb

CHASE_DISTANCE_M, CHASE_PITCH_DEG, CHASE_HEIGHT_M = 9.0, -18.0, 1.0
TRAIL_EVERY_TICKS = 2
TEXT_RGB = (0.05, 0.05, 0.05)
TRAIL_RGB = (0.1, 0.3, 0.9)
"""The driven path's colour of a run that is not a comparison run (a comparison run: its own colour)."""
WINDOW_SIZE = (960, 540)
REALTIME_SHORTFALL = 0.9
"""A run whose achieved real-time factor is below this share of the one asked for says so."""


def check_display(command: str) -> None:
    """SimcarError unless there is an X display to open the window on."""
    if not os.environ.get("DISPLAY"):
        raise SimcarError(f"--gui needs a display; on a headless machine run it under a virtual one: "
                          f"xvfb-run -a simcar {command} --gui ...")


def check_realtime(factor: float) -> float:
    if not (math.isfinite(factor) and 0.05 <= factor <= 100.0):
        raise SimcarError(f"--realtime {factor} is impossible; give a factor from 0.05 to 100 (1 = real time)")
    return float(factor)


def check_every(seconds: float | None) -> float | None:
    if seconds is not None and not (math.isfinite(seconds) and 0.05 <= seconds <= 3600.0):
        raise SimcarError(f"--screenshot-every {seconds} is impossible; give 0.05 to 3600 simulated seconds")
    return None if seconds is None else float(seconds)


class _GuiPlant(PyBulletPlant):
    """The PyBullet car in a GUI window with the road's pictures; saves the view before closing."""

    def __init__(self, track: Track, cfg: SimConfig, start_speed_m_s: float, view: "LiveView") -> None:
        w, h = WINDOW_SIZE
        super().__init__(track, cfg, start_speed_m_s, mode=p.GUI, visual=True, options=f"--width={w} --height={h}")
        self.view = view

    def close(self) -> None:
        if self._open:
            self.view.run_ended()
        super().close()


class LiveView:
    """A `plant_factory` that opens the car in a GUI window, and the `on_tick` that draws and paces it."""

    def __init__(self, realtime: float = 1.0, screenshot: Path | None = None,
                 screenshot_every_s: float | None = None) -> None:
        self.realtime = check_realtime(realtime)
        self.screenshot = screenshot
        self.every_s = check_every(screenshot_every_s)
        self.plant: PyBulletPlant | None = None
        self.screenshots: list[Path] = []
        self.achieved_realtime: list[float] = []
        self._trail_rgb, self._run_label = TRAIL_RGB, None

    def options(self, run_name: str | None = None, label: str | None = None) -> dict:
        """simulate()'s plant_factory and on_tick for the next run: a comparison run (`run_name`, one of
        `simcar compare`'s) has its trail in its colour (simcar.output.run_styles) and its label above the car."""
        self._trail_rgb = TRAIL_RGB if run_name is None else tuple(c / 255 for c in run_rgb(run_name))
        self._run_label = label
        return {"plant_factory": self.plant_factory, "on_tick": self.on_tick}

    def plant_factory(self, track: Track, cfg: SimConfig, start_speed_m_s: float) -> PyBulletPlant:
        try:
            plant = _GuiPlant(track, cfg, start_speed_m_s, self)
        except p.error as exc:
            raise SimcarError(f"--gui could not open PyBullet's window ({exc}); check DISPLAY, or run under "
                              "xvfb-run -a") from None
        c = plant.client
        p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=c)
        p.configureDebugVisualizer(p.COV_ENABLE_SHADOWS, 0, physicsClientId=c)
        add_reference_path(c, track, (0.96, 0.80, 0.15, 1.0))
        self.plant = plant
        self._period_s = cfg.control.control_period_s
        self._texts = [-1, -1, -1, -1]
        self._last_xyz: tuple[float, float, float] | None = None
        self._t0_wall = time.perf_counter()
        self._t_sim = 0.0
        self._next_shot_s = self.every_s
        self._run_index = len(self.achieved_realtime)
        return plant

    def on_tick(self, row: dict[str, float]) -> None:
        c = self.plant.client
        x, y, z, yaw = row["x"], row["y"], row["z"], row["yaw"]
        p.resetDebugVisualizerCamera(CHASE_DISTANCE_M, math.degrees(yaw) - 90.0, CHASE_PITCH_DEG,
                                     [x, y, z + CHASE_HEIGHT_M], physicsClientId=c)
        k = int(round(row["t"] / self._period_s))
        if self._last_xyz is not None and k % TRAIL_EVERY_TICKS == 0:
            p.addUserDebugLine(self._last_xyz, (x, y, z + 0.1), self._trail_rgb, 3.0, physicsClientId=c)
        if self._last_xyz is None or k % TRAIL_EVERY_TICKS == 0:
            self._last_xyz = (x, y, z + 0.1)
        lines = (f"speed {3.6 * row['speed']:5.1f} km/h",
                 f"lateral error {row['lateral_error']:+.3f} m",
                 f"command {row['steering_wheel_angle_cmd']:+.3f} rad / angle {row['steering_wheel_angle']:+.3f} rad")
        if self._run_label:
            lines = (self._run_label, *lines)
        for i, text in enumerate(lines):
            rgb = self._trail_rgb if self._run_label and i == 0 else TEXT_RGB
            self._texts[i] = p.addUserDebugText(text, (x, y, z + 3.2 - 0.45 * i), rgb, 1.3,
                                                replaceItemUniqueId=self._texts[i], physicsClientId=c)
        self._t_sim = row["t"] + self._period_s
        if self.screenshot is not None and self._next_shot_s is not None and row["t"] >= self._next_shot_s - 1e-9:
            self.screenshots.append(self._save_screenshot(f"_{self._next_shot_s:g}s"))
            self._next_shot_s += self.every_s
        ahead_s = self._t_sim / self.realtime - (time.perf_counter() - self._t0_wall)
        if ahead_s > 0:
            time.sleep(ahead_s)

    def run_ended(self) -> None:
        """At the run's end: the last screenshot, and one line if the real-time factor fell short."""
        if self.screenshot is not None:
            self.screenshots.append(self._save_screenshot(f"_{self._run_index + 1}" if self._run_index else ""))
        wall = time.perf_counter() - self._t0_wall
        achieved = self._t_sim / wall if wall > 0 else math.inf
        self.achieved_realtime.append(achieved)
        if self._t_sim > 1.0 and achieved < REALTIME_SHORTFALL * self.realtime:
            print(f"simcar: --realtime {self.realtime:g} held {achieved:.2f}x: the window renders slower than "
                  "that here", file=sys.stderr)

    def _save_screenshot(self, suffix: str) -> Path:
        """What the window shows, from the X server's framebuffer, as `screenshot` with `suffix` in its name."""
        from PIL import ImageGrab
        w, h = WINDOW_SIZE
        try:
            image = ImageGrab.grab(bbox=(0, 0, w, h), xdisplay=os.environ.get("DISPLAY"))
        except OSError as exc:
            raise SimcarError(f"--screenshot could not read the window from the X server ({exc})") from None
        path = self.screenshot.with_name(f"{self.screenshot.stem}{suffix}{self.screenshot.suffix}")
        from simcar.output.atomic import atomic_write
        return atomic_write(path, lambda tmp: image.convert("RGB").save(tmp, format="PNG"))
