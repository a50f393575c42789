"""The PyBullet scene of a track: ground, road surface, lane markings, cones.

Shared by the simulation (collision only) and the renderer (with visuals).
Flat tracks stand on a plane; a track with height (the slope) gets a
triangle-mesh road surface that the car really drives on.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from simcar.tracks import Track

GRASS_RGBA = (0.33, 0.50, 0.27, 1.0)
ASPHALT_RGBA = (0.26, 0.26, 0.28, 1.0)
MARKING_RGBA = (0.95, 0.95, 0.92, 1.0)
CENTRE_RGBA = (0.96, 0.80, 0.15, 1.0)
CONE_RGBA = (1.0, 0.45, 0.0, 1.0)
SHOULDER_M = 12.0
"""Drivable ground each side of the paved road on tracks with height."""


@dataclass
class World:
    """Body ids of a built scene."""

    ground_id: int
    visual_ids: list[int]


def _strip(track: Track, left_m: float, right_m: float, z_lift_m: float, step: int = 4,
           mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangle indices of a strip between offsets `right_m` and `left_m` of the path."""
    idx = np.arange(0, len(track.s_m), step)
    if idx[-1] != len(track.s_m) - 1:
        idx = np.append(idx, len(track.s_m) - 1)
    xyz = track.xyz[idx]
    h = track.heading_rad[idx]
    normal = np.column_stack([-np.sin(h), np.cos(h), np.zeros_like(h)])
    left = xyz + normal * left_m + [0, 0, z_lift_m]
    right = xyz + normal * right_m + [0, 0, z_lift_m]
    verts = np.empty((2 * len(idx), 3))
    verts[0::2], verts[1::2] = right, left
    tris = []
    keep = np.ones(len(idx) - 1, bool) if mask is None else mask[idx[:-1]]
    for i in range(len(idx) - 1):
        if not keep[i]:
            continue
        a, b, c, d = 2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3
        tris += [a, c, b, b, c, d]   # counter-clockwise seen from above
    return verts, np.array(tris, dtype=np.int32)


def _mesh_body(client: int, verts: np.ndarray, tris: np.ndarray, rgba, collision: bool) -> int:
    if len(tris) == 0:
        return -1
    vis = p.createVisualShape(p.GEOM_MESH, vertices=verts.tolist(), indices=tris.tolist(), rgbaColor=rgba,
                              physicsClientId=client)
    col = -1
    if collision:
        col = p.createCollisionShape(p.GEOM_MESH, vertices=verts.tolist(), indices=tris.tolist(),
                                     flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client)
    return p.createMultiBody(0, col, vis, physicsClientId=client)


def has_height(track: Track) -> bool:
    return float(np.ptp(track.xyz[:, 2])) > 0.01


def build_world(client: int, track: Track, friction: float, visual: bool) -> World:
    """Add the track's ground (and, with `visual`, its road, markings and cones) to `client`."""
    half = track.road_width_m / 2
    visual_ids: list[int] = []
    if has_height(track):
        # the road and its shoulders as one collision mesh, a plane far below as a backstop
        verts, tris = _strip(track, half + SHOULDER_M, -half - SHOULDER_M, 0.0, step=2)
        ground = _mesh_body(client, verts, tris, GRASS_RGBA, collision=True)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        backstop = p.createMultiBody(0, plane, -1, [0, 0, float(track.xyz[:, 2].min()) - 0.5],
                                     physicsClientId=client)
        p.changeDynamics(backstop, -1, lateralFriction=friction, physicsClientId=client)
    else:
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        vis = -1
        if visual:
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[2000, 2000, 0.005], rgbaColor=GRASS_RGBA,
                                      visualFramePosition=[0, 0, -0.006], physicsClientId=client)
        ground = p.createMultiBody(0, plane, vis, physicsClientId=client)
    p.changeDynamics(ground, -1, lateralFriction=friction, rollingFriction=0.0, spinningFriction=0.0,
                     restitution=0.0, physicsClientId=client)
    if visual:
        visual_ids += _road_visuals(client, track)
    return World(ground, visual_ids)


def _road_visuals(client: int, track: Track) -> list[int]:
    half = track.road_width_m / 2
    ids = [_mesh_body(client, *_strip(track, half, -half, 0.01), ASPHALT_RGBA, collision=False)]
    for off in (half - 0.3, -half + 0.3):   # solid edge lines
        ids.append(_mesh_body(client, *_strip(track, off + 0.06, off - 0.06, 0.02), MARKING_RGBA, False))
    dash = (np.floor(track.s_m / 3.0) % 2 == 0)   # 3 m dashes, 3 m gaps on the centre line
    ids.append(_mesh_body(client, *_strip(track, 0.06, -0.06, 0.02, step=1, mask=dash), CENTRE_RGBA, False))
    if len(track.cones_xy):
        cone_vis = p.createVisualShape(p.GEOM_CYLINDER, radius=0.15, length=0.7, rgbaColor=CONE_RGBA,
                                       physicsClientId=client)
        for x, y in track.cones_xy:
            z = float(track.xyz[np.argmin((track.xyz[:, 0] - x) ** 2 + (track.xyz[:, 1] - y) ** 2), 2])
            ids.append(p.createMultiBody(0, -1, cone_vis, [x, y, z + 0.35], physicsClientId=client))
    return [i for i in ids if i >= 0]
