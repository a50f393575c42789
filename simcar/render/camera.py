"""Camera rigs for replayed runs, and the OpenGL matrices they need (pure NumPy).

A rig turns the per-frame pose of what it follows (x, y, z, yaw, speed)
into per-frame eye and target points. The chase and top rigs smooth what
they follow with an exponential filter that is fed forward along the
smoothed heading, so the picture does not shake with the car's oscillation
but does not lag behind it at constant speed either.

Matrices are 16 floats in OpenGL's column-major order, as PyBullet takes them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simcar.errors import SimcarError

CAMERAS = ("chase", "top", "orbit")
FAR_M = 400.0
NEAR_M = 2.0
"""Near clipping plane of the chase and orbit cameras: as far out as the car allows, because the
eglRenderer's depth buffer has only 16 bits and its precision scales with the near distance."""
POSITION_TAU_S = 0.5
"""Time constant of the smoothing of the followed position (chase, top, orbit)."""
YAW_TAU_S = 0.8
"""Time constant of the smoothing of the followed heading (chase)."""
CHASE_BACK_M, CHASE_UP_M, CHASE_AHEAD_M, CHASE_FOV_DEG = 10.0, 4.2, 7.0, 50.0
TOP_HEIGHT_M, TOP_FOV_DEG, TOP_NEAR_M = 45.0, 25.0, 15.0
ORBIT_RADIUS_M, ORBIT_UP_M, ORBIT_PERIOD_S, ORBIT_FOV_DEG = 12.0, 4.5, 24.0, 50.0


@dataclass
class Shots:
    """Per-frame camera placement: eye and target (N, 3) m, up (3,), vertical field of view, near plane."""

    eye_m: np.ndarray
    target_m: np.ndarray
    up: np.ndarray
    fov_deg: float
    near_m: float = NEAR_M


def smooth_follow(xyz_m: np.ndarray, yaw_rad: np.ndarray, speed_m_s: np.ndarray,
                  dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exponentially smoothed position (N, 3) and yaw (N,), fed forward at `speed_m_s` along the heading."""
    a_pos = 1.0 - math.exp(-dt_s / POSITION_TAU_S)
    a_yaw = 1.0 - math.exp(-dt_s / YAW_TAU_S)
    yaw = np.unwrap(yaw_rad)
    pos_s = np.empty_like(xyz_m)
    yaw_s = np.empty_like(yaw)
    pos_s[0], yaw_s[0] = xyz_m[0], yaw[0]
    for k in range(1, len(yaw)):
        yaw_s[k] = yaw_s[k - 1] + a_yaw * (yaw[k] - yaw_s[k - 1])
        step = speed_m_s[k] * dt_s
        predicted = pos_s[k - 1] + (step * math.cos(yaw_s[k]), step * math.sin(yaw_s[k]), 0.0)
        pos_s[k] = predicted + a_pos * (xyz_m[k] - predicted)
    return pos_s, yaw_s


def rig(camera: str, xyz_m: np.ndarray, yaw_rad: np.ndarray, speed_m_s: np.ndarray, dt_s: float) -> Shots:
    """Camera placement for every frame of a followed pose sampled every `dt_s` seconds."""
    pos, yaw = smooth_follow(xyz_m, yaw_rad, speed_m_s, dt_s)
    heading = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)])
    up_z = np.array([0.0, 0.0, 1.0])
    if camera == "chase":
        eye = pos - CHASE_BACK_M * heading + CHASE_UP_M * up_z
        target = pos + CHASE_AHEAD_M * heading + 0.8 * up_z
        return Shots(eye, target, up_z, CHASE_FOV_DEG)
    if camera == "top":
        # straight down, world +x to the right of the picture and +y (left of the car) up
        return Shots(pos + TOP_HEIGHT_M * up_z, pos, np.array([0.0, 1.0, 0.0]), TOP_FOV_DEG, TOP_NEAR_M)
    if camera == "orbit":
        angle = yaw[0] + math.pi + 2 * math.pi * np.arange(len(yaw)) * dt_s / ORBIT_PERIOD_S
        around = np.column_stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)])
        eye = pos + ORBIT_RADIUS_M * around + ORBIT_UP_M * up_z
        return Shots(eye, pos + 0.7 * up_z, up_z, ORBIT_FOV_DEG)
    raise SimcarError(f"unknown camera {camera!r}; choose one of {', '.join(CAMERAS)}")


def view_matrix(eye_m: np.ndarray, target_m: np.ndarray, up: np.ndarray) -> list[float]:
    """OpenGL look-at matrix, column-major."""
    f = target_m - eye_m
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.identity(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -(m[:3, :3] * eye_m).sum(axis=1)   # not `@`: see ReplayScene.place
    return m.T.ravel().tolist()


def frustum_matrix(left: float, right: float, bottom: float, top: float, near: float,
                   far: float = FAR_M) -> list[float]:
    """OpenGL perspective matrix for the near-plane window [left, right] x [bottom, top], column-major."""
    m = np.zeros((4, 4))
    m[0, 0] = 2 * near / (right - left)
    m[1, 1] = 2 * near / (top - bottom)
    m[0, 2] = (right + left) / (right - left)
    m[1, 2] = (top + bottom) / (top - bottom)
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2 * far * near / (far - near)
    m[3, 2] = -1.0
    return m.T.ravel().tolist()


def horizon_row(view: list[float], fov_deg: float, height_px: int) -> float:
    """Picture row of the horizon (the vanishing line of level ground) for a camera without roll;
    -inf for a camera looking straight down or up."""
    m = np.reshape(view, (4, 4)).T
    forward = -m[2, :3]
    level = np.array([forward[0], forward[1], 0.0])
    if np.linalg.norm(level) < 1e-9:
        return -math.inf
    level /= np.linalg.norm(level)
    ndc_y = (m[1, :3] * level).sum() / (forward * level).sum() / math.tan(math.radians(fov_deg) / 2)
    return (1.0 - ndc_y) / 2.0 * height_px


def tile_projections(width_px: int, height_px: int, fov_deg: float, near_m: float, tile_w_px: int,
                     tile_h_px: int, first_row: int = 0) -> list[tuple[slice, slice, list[float]]]:
    """Split the rows from `first_row` down of a picture into tiles of at most tile_w x tile_h pixels:
    (rows, columns, projection) each.

    Rendering the tiles with off-axis projections and putting them side by side
    gives exactly the picture one projection of the whole size would give.
    """
    top = near_m * math.tan(math.radians(fov_deg) / 2)
    right = top * width_px / height_px
    tiles = []
    for r0 in range(first_row, height_px, tile_h_px):
        r1 = min(r0 + tile_h_px, height_px)
        for c0 in range(0, width_px, tile_w_px):
            c1 = min(c0 + tile_w_px, width_px)
            proj = frustum_matrix(-right + 2 * right * c0 / width_px, -right + 2 * right * c1 / width_px,
                                  top - 2 * top * r1 / height_px, top - 2 * top * r0 / height_px, near_m)
            tiles.append((slice(r0, r1), slice(c0, c1), proj))
    return tiles
