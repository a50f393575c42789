"""The replay scene: a PyBullet DIRECT client that shows logged runs.

It rebuilds the track (ground, road, markings, cones) and one car per
replayed run, places every car from its logged pose for each frame (no
physics runs) and renders camera images headless, through PyBullet's
`eglRenderer` plugin (Mesa's llvmpipe on CPU machines, the GPU where there
is one) or, where EGL cannot start, through the TinyRenderer.

Quirks of the plugin that shape this module and its neighbours:
- it renders into a fixed 1024 x 768 buffer and stretches anything larger,
  so larger pictures are rendered as tiles with off-axis projections;
- it draws a shadow map on every call (about 40 ms of llvmpipe time, at any
  picture size) unless the projective-texture mode is on; with the plain
  white default texture that mode gives the same lit picture, minus the pass;
- its depth buffer has 16 bits, hence the cameras' far-out near planes and
  the world's non-overlapping road strips;
- it draws nothing for meshes given as vertex lists (the world writes OBJ
  files) and it crashes on a body whose only shape is a plane.
"""
from __future__ import annotations

import math
import os
import pkgutil
import re
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pybullet as p

from simcar.render.camera import horizon_row, tile_projections
from simcar.plant.tracks import Track
from simcar.resources import urdf_file
from simcar.plant.road import add_reference_path, build_world

EGL_TILE_PX = (1024, 768)
"""The eglRenderer plugin's buffer: the largest picture one call renders unstretched."""
PATH_RGBA = (0.2, 0.95, 1.0, 1.0)
STEER_JOINTS = ("front_left_steer", "front_right_steer")
SPIN_JOINTS = ("front_left_wheel_spin", "front_right_wheel_spin", "rear_left_wheel_spin", "rear_right_wheel_spin")
PARKED_XYZ_M = (0.0, 0.0, -1000.0)
"""Where cars wait that another panel shows: beyond every camera's far plane."""
CLEAR_RGB = {"egl": (178, 178, 204), "tiny": (255, 255, 255)}
"""What each renderer shows where nothing is drawn: the sky fades into it at the horizon."""
SKY_TOP_RGB = (96, 140, 205)
TALLEST_M = 2.5
"""Nothing in the scene stands higher than this above the track (car roof 1.5 m, posts 1 m)."""

_PROBE = """
import pkgutil, pybullet as p
c = p.connect(p.DIRECT)
egl = pkgutil.get_loader("eglRenderer")
assert egl is not None, "this pybullet has no eglRenderer plugin"
assert p.loadPlugin(egl.get_filename(), "_eglRendererPlugin", physicsClientId=c) >= 0, "loadPlugin failed"
img = p.getCameraImage(8, 8, renderer=p.ER_BULLET_HARDWARE_OPENGL, physicsClientId=c)
assert img[2][..., :3].any(), "EGL returned a blank image"
print("EGL-OK")
"""
_probe_result: tuple[bool, str] | None = None


def egl_status() -> tuple[bool, str]:
    """(True, "") where EGL starts on this machine, else (False, why not).

    EGL is tried in a child process: the plugin exits the whole process when
    it finds no EGL display. The answer is kept for the life of the process.
    """
    global _probe_result
    if _probe_result is None:
        try:
            run = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120)
            if "EGL-OK" in run.stdout:
                _probe_result = (True, "")
            else:
                lines = (run.stderr or "").strip().splitlines()
                _probe_result = (False, lines[-1] if lines else f"EGL probe exited with status {run.returncode}")
        except (OSError, subprocess.TimeoutExpired) as exc:
            _probe_result = (False, f"EGL probe failed ({exc})")
    return _probe_result


@contextmanager
def _quiet_c_output():
    """Silence what PyBullet's C++ prints on stdout/stderr (plugin banners, mesh warnings)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _car_urdf(folder: Path, index: int, paint_rgba, alpha: float) -> Path:
    """A copy of the MKZ URDF with the body paint replaced and every colour at `alpha`."""
    text = urdf_file().read_text()
    text = re.sub(r'(<material name="paint"><color rgba=")[^"]*"',
                  lambda m: m.group(1) + " ".join(f"{c:.3f}" for c in paint_rgba[:3]) + ' 1"', text)
    text = re.sub(r'<color rgba="([\d.]+) ([\d.]+) ([\d.]+) [\d.]+"',
                  lambda m: f'<color rgba="{m.group(1)} {m.group(2)} {m.group(3)} {alpha:.3f}"', text)
    path = folder / f"car{index}.urdf"
    path.write_text(text)
    return path


class ReplayScene:
    """The track and one car per run in a DIRECT client; renders with `renderer` ('egl' or 'tiny')."""

    def __init__(self, track: Track, paints: list[tuple[float, float, float]], alphas: list[float],
                 renderer: str, reference_path: bool) -> None:
        self.renderer = renderer
        self.client = p.connect(p.DIRECT)
        try:
            with _quiet_c_output():
                if renderer == "egl":
                    egl = pkgutil.get_loader("eglRenderer")
                    if egl is None or p.loadPlugin(egl.get_filename(), "_eglRendererPlugin",
                                                   physicsClientId=self.client) < 0:
                        self.renderer = "tiny"
                build_world(self.client, track, 1.0, visual=True)
                if reference_path:
                    add_reference_path(self.client, track, PATH_RGBA)
                with tempfile.TemporaryDirectory(prefix="simcar-car-") as folder:
                    self.cars = [p.loadURDF(str(_car_urdf(Path(folder), i, paint, alpha)),
                                            physicsClientId=self.client)
                                 for i, (paint, alpha) in enumerate(zip(paints, alphas))]
        except BaseException:
            self.close()
            raise
        names = [{p.getJointInfo(b, j, physicsClientId=self.client)[1].decode(): j
                  for j in range(p.getNumJoints(b, physicsClientId=self.client))} for b in self.cars]
        self._steer = [[n[j] for j in STEER_JOINTS] for n in names]
        self._spin = [[n[j] for j in SPIN_JOINTS] for n in names]
        # PyBullet places a base by its inertial frame; the logs give the rear-axle pose
        self._com_offset_m = [np.array(p.getDynamicsInfo(b, -1, physicsClientId=self.client)[3])
                              for b in self.cars]
        self._tiles: dict[tuple[int, int, float, float, int], list] = {}
        self._skies: dict[tuple[int, int], np.ndarray] = {}
        self._top_z_m = float(track.xyz[:, 2].max()) + TALLEST_M
        self._renderer_id = p.ER_BULLET_HARDWARE_OPENGL if self.renderer == "egl" else p.ER_TINY_RENDERER
        self._flags = p.ER_NO_SEGMENTATION_MASK | (p.ER_USE_PROJECTIVE_TEXTURE if self.renderer == "egl" else 0)

    def place(self, car: int, axle_xyz_m, quaternion_xyzw, steer_rad, spin_rad) -> None:
        """Put `car` at a logged pose: rear-axle position, orientation, road-wheel and wheel-spin angles."""
        c, body = self.client, self.cars[car]
        rot = np.reshape(p.getMatrixFromQuaternion(quaternion_xyzw), (3, 3))
        # (elementwise rather than `@`: a BLAS call wakes OpenBLAS threads that spin on the renderer's cores)
        com = np.asarray(axle_xyz_m) + (rot * self._com_offset_m[car]).sum(axis=1)
        p.resetBasePositionAndOrientation(body, com.tolist(), quaternion_xyzw, physicsClientId=c)
        for j, angle in zip(self._steer[car], steer_rad):
            p.resetJointState(body, j, float(angle), physicsClientId=c)
        for j, angle in zip(self._spin[car], spin_rad):
            p.resetJointState(body, j, float(angle), physicsClientId=c)

    def park(self, car: int) -> None:
        """Move `car` out of every camera's sight."""
        p.resetBasePositionAndOrientation(self.cars[car], PARKED_XYZ_M, (0, 0, 0, 1), physicsClientId=self.client)

    def _sky(self, w: int, rows: int) -> np.ndarray:
        """Sky for the top `rows` rows: blue at the top, fading to the renderer's clear colour."""
        if (w, rows) not in self._skies:
            f = (np.arange(rows) / max(rows - 1, 1)) ** 0.8
            column = (np.outer(1 - f, SKY_TOP_RGB) + np.outer(f, CLEAR_RGB[self.renderer])).astype(np.uint8)
            self._skies[(w, rows)] = np.repeat(column[:, None, :], w, axis=1)
        return self._skies[(w, rows)]

    def render_into(self, out: np.ndarray, view: list[float], fov_deg: float, near_m: float,
                    eye_z_m: float) -> None:
        """Render the camera `view` (eye at height `eye_z_m`) into `out`, an (H, W, 3) uint8 array.

        Where the whole scene lies below the eye, it lies below the horizon too:
        the rows above it are painted as sky and not rendered (pixels cost time).
        """
        h, w = out.shape[:2]
        first = 0
        horizon = horizon_row(view, fov_deg, h)
        if eye_z_m > self._top_z_m and horizon > 2:
            first = min(math.floor(horizon) - 2, h - 1)
            out[:first] = self._sky(w, first)
        key = (w, h, fov_deg, near_m, first)
        if key not in self._tiles:
            tile_w, tile_h = EGL_TILE_PX if self.renderer == "egl" else (w, h)
            self._tiles[key] = tile_projections(w, h, fov_deg, near_m, tile_w, tile_h, first)
        for rows, cols, proj in self._tiles[key]:
            tw, th = cols.stop - cols.start, rows.stop - rows.start
            extra = {"projectiveTextureView": view, "projectiveTextureProj": proj} if self.renderer == "egl" else {}
            img = p.getCameraImage(tw, th, view, proj, renderer=self._renderer_id, flags=self._flags,
                                   shadow=0, physicsClientId=self.client, **extra)
            out[rows, cols] = np.reshape(img[2], (th, tw, 4))[..., :3]

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            with _quiet_c_output():
                p.disconnect(self.client)
        self.client = None
