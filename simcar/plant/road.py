"""The PyBullet scene of a track: ground, road surface, lane markings, cones.

Shared by the simulation (collision only) and the renderer (with visuals).
Flat tracks stand on a plane; a track with height (the slope) gets a
triangle-mesh road surface that the car really drives on.

Visual meshes are written as Wavefront OBJ files to a temporary folder and
loaded by file name: PyBullet's eglRenderer plugin draws nothing for meshes
given as vertex lists, while both renderers draw OBJ files. The folder is
removed once the bodies exist (the renderers keep their own copy).
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from simcar.plant import portable_math as pm
from simcar.plant.tracks import Track

GRASS_RGBA = (0.33, 0.50, 0.27, 1.0)
ASPHALT_RGBA = (0.26, 0.26, 0.28, 1.0)
MARKING_RGBA = (0.95, 0.95, 0.92, 1.0)
CENTRE_RGBA = (0.96, 0.80, 0.15, 1.0)
CONE_RGBA = (1.0, 0.45, 0.0, 1.0)
CONE_BAND_RGBA = (0.97, 0.97, 0.97, 1.0)
CONE_BASE_RGBA = (0.12, 0.12, 0.12, 1.0)
POST_RGBA = (0.93, 0.93, 0.90, 1.0)
POST_BAND_RGBA = (0.10, 0.10, 0.10, 1.0)
SHOULDER_M = 12.0
"""Drivable ground each side of the paved road on tracks with height."""
ROAD_Z_M = 0.01
"""Height of the road's picture above the surface the car drives on."""
GROUND_VISUAL_Z_M = -0.10
"""The flat ground's picture lies this far below the road: the eglRenderer's depth buffer has
16 bits, so surfaces closer than this flicker through each other at a distance."""
EDGE_LINE_IN_M, LINE_HALF_WIDTH_M, DASH_M = 0.3, 0.06, 3.0
POST_EVERY_M, POST_OUT_M, POST_HEIGHT_M = 10.0, 1.2, 1.0
"""Delineator posts beside the road: they show the speed in a chase view."""
CONE_HEIGHT_M = 0.70
CONE_BASE_RADIUS_M = 0.16


@dataclass
class World:
    """Body ids of a built scene."""

    ground_id: int
    visual_ids: list[int]


COLLISION_STRIPS = 12
"""The collision mesh of a road with height is this many strips across (cells ~0.5 m x 1.1 m on a
9 m road with shoulders), built with Bullet's internal-edge correction (GEOM_CONCAVE_INTERNAL_EDGE).
One strip of long, thin triangles across the whole width made the sphere wheels bounce between
triangles. Measured with the tyre-load filter on, steering held straight, 10 s at 40 km/h up a
straight 5 % grade: lateral offset at the end 0.27 m with 1 strip, 0.09 m with 4, 0.007 m with 12
(the largest offset on the way, at the abrupt grade change, is 0.15 m: tests/test_vehicle_dynamics.py).
The internal-edge flag alone, without strips or filter, left crest_road's no-delay max error at
0.36 m (0.43 m without it); its share in the final figures was not measured apart."""


def _strip(track: Track, left_m: float, right_m: float, z_lift_m: float, step: int = 4,
           mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangle indices of a strip between offsets `right_m` and `left_m` of the path."""
    idx = np.arange(0, len(track.s_m), step)
    if idx[-1] != len(track.s_m) - 1:
        idx = np.append(idx, len(track.s_m) - 1)
    xyz = track.xyz[idx]
    h = track.heading_rad[idx]
    normal = np.column_stack([-pm.sin(h), pm.cos(h), np.zeros_like(h)])
    left = xyz + normal * left_m + [0, 0, z_lift_m + float(track.surface_rise_m(left_m))]
    right = xyz + normal * right_m + [0, 0, z_lift_m + float(track.surface_rise_m(right_m))]
    verts = np.empty((2 * len(idx), 3))
    verts[0::2], verts[1::2] = right, left
    keep = np.ones(len(idx) - 1, bool) if mask is None else mask[idx[:-1]]
    a = 2 * np.flatnonzero(keep)
    # two triangles per quad, counter-clockwise seen from above
    tris = np.column_stack([a, a + 2, a + 1, a + 1, a + 2, a + 3]).ravel().astype(np.int32)
    return verts, tris


def _vertex_normals(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Area-weighted mean of the normals of the faces around each vertex."""
    t = tris.reshape(-1, 3)
    face = np.cross(verts[t[:, 1]] - verts[t[:, 0]], verts[t[:, 2]] - verts[t[:, 0]])
    normals = np.zeros_like(verts)
    for k in range(3):
        np.add.at(normals, t[:, k], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.tile([0.0, 0.0, 1.0], (len(verts), 1)), where=length > 0)


def _write_obj(path: Path, verts: np.ndarray, tris: np.ndarray, normals: np.ndarray | None = None) -> Path:
    if normals is None:
        normals = _vertex_normals(verts, tris)
    t = tris.reshape(-1, 3) + 1
    lines = [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in verts]
    lines += [f"vn {x:.4f} {y:.4f} {z:.4f}" for x, y, z in normals]
    lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in t]
    path.write_text("\n".join(lines) + "\n")
    return path


class _MeshFolder:
    """Writes each visual mesh to its own OBJ file in a temporary folder."""

    def __init__(self, client: int, folder: str) -> None:
        self.client = client
        self.folder = Path(folder)
        self.count = 0

    def visual(self, verts: np.ndarray, tris: np.ndarray, rgba, normals: np.ndarray | None = None) -> int:
        self.count += 1
        path = _write_obj(self.folder / f"mesh{self.count}.obj", verts, tris, normals)
        return p.createVisualShape(p.GEOM_MESH, fileName=str(path), rgbaColor=rgba, physicsClientId=self.client)

    def body(self, verts: np.ndarray, tris: np.ndarray, rgba) -> int:
        """A visual-only body (no collision) showing the mesh; -1 for an empty mesh."""
        if len(tris) == 0:
            return -1
        return p.createMultiBody(0, -1, self.visual(verts, tris, rgba), physicsClientId=self.client)


def has_height(track: Track) -> bool:
    """The track needs a triangle-mesh road: its path climbs, or its road is not flat across."""
    return float(np.ptp(track.xyz[:, 2])) > 0.01 or track.crossfall != 0.0


def build_world(client: int, track: Track, friction: float, visual: bool) -> World:
    """Add the track's ground (and, with `visual`, its road, markings and cones) to `client`."""
    with tempfile.TemporaryDirectory(prefix="simcar-world-") as folder:
        world = _build(client, track, friction, _MeshFolder(client, folder) if visual else None)
    return world


def _build(client: int, track: Track, friction: float, meshes: _MeshFolder | None) -> World:
    half = track.road_width_m / 2
    visual_ids: list[int] = []
    if has_height(track):
        # the road and its shoulders as one collision mesh, a plane far below as a backstop
        edges = np.linspace(-half - SHOULDER_M, half + SHOULDER_M, COLLISION_STRIPS + 1)
        verts, tris = _merge([_strip(track, hi, lo, 0.0, step=2) for lo, hi in zip(edges[:-1], edges[1:])])
        col = p.createCollisionShape(p.GEOM_MESH, vertices=verts.tolist(), indices=tris.tolist(),
                                     flags=p.GEOM_FORCE_CONCAVE_TRIMESH | p.GEOM_CONCAVE_INTERNAL_EDGE,
                                     physicsClientId=client)
        # pictured: the shoulders only, beside (not under) the road's picture
        vis = meshes.visual(*_merge([_strip(track, half + SHOULDER_M, half, 0.0, step=1),
                                     _strip(track, -half, -half - SHOULDER_M, 0.0, step=1)]),
                            GRASS_RGBA) if meshes else -1
        ground = p.createMultiBody(0, col, vis, physicsClientId=client)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        backstop_z = min(float(track.xyz[:, 2].min()), float(verts[:, 2].min())) - 0.5
        backstop = p.createMultiBody(0, plane, -1, [0, 0, backstop_z], physicsClientId=client)
        p.changeDynamics(backstop, -1, lateralFriction=friction, physicsClientId=client)
        if meshes:
            visual_ids.append(meshes.body(*_ground_quad(track, backstop_z), GRASS_RGBA))
    else:
        # (the eglRenderer plugin crashes on a body whose only shape is a plane: the ground keeps its picture)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        vis = meshes.visual(*_ground_quad(track, GROUND_VISUAL_Z_M), GRASS_RGBA) if meshes else -1
        ground = p.createMultiBody(0, plane, vis, physicsClientId=client)
    # contactProcessingThreshold 0: a wheel on the triangle-mesh road keeps its contact instead of
    # bouncing between triangles (it lost contact in 40 % of the steps without it)
    p.changeDynamics(ground, -1, lateralFriction=friction, rollingFriction=0.0, spinningFriction=0.0,
                     restitution=0.0, contactProcessingThreshold=0.0, physicsClientId=client)
    if meshes:
        visual_ids += _road_visuals(meshes, track)
    return World(ground, [i for i in visual_ids if i >= 0])


def _merge(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """One mesh of several (vertices, triangle indices) meshes."""
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    return (np.vstack([v for v, _ in parts]),
            np.concatenate([t + o for (_, t), o in zip(parts, offsets)]).astype(np.int32))


def _ground_quad(track: Track, z_m: float, half_m: float = 2000.0) -> tuple[np.ndarray, np.ndarray]:
    cx, cy = track.xyz[:, :2].mean(axis=0)
    verts = np.array([[cx - half_m, cy - half_m, z_m], [cx + half_m, cy - half_m, z_m],
                      [cx + half_m, cy + half_m, z_m], [cx - half_m, cy + half_m, z_m]])
    return verts, np.array([0, 1, 2, 0, 2, 3], np.int32)


def _frustum(r_bottom: float, r_top: float, z_bottom: float, z_top: float,
             segments: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The side of a truncated cone about the z axis, with smooth outward normals."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.column_stack([np.cos(a), np.sin(a)])
    verts = np.vstack([np.column_stack([ring * r_bottom, np.full(segments, z_bottom)]),
                       np.column_stack([ring * r_top, np.full(segments, z_top)])])
    slope = (r_bottom - r_top) / (z_top - z_bottom)
    n = np.column_stack([ring, np.full(segments, slope)])
    normals = np.vstack([n, n]) / np.linalg.norm(n[0])
    k = np.arange(segments)
    k1 = (k + 1) % segments
    tris = np.column_stack([k, k1, k + segments, k1, k1 + segments, k + segments]).ravel().astype(np.int32)
    return verts, tris, normals


def _road_visuals(meshes: _MeshFolder, track: Track) -> list[int]:
    """Asphalt, edge lines and the dashed centre line as side-by-side strips that never overlap
    (overlapping surfaces would flicker), then delineator posts and cones."""
    half, w = track.road_width_m / 2, LINE_HALF_WIDTH_M
    edge = half - EDGE_LINE_IN_M
    dash = np.floor(track.s_m / DASH_M) % 2 == 0   # 3 m dashes, 3 m gaps

    def strip(left: float, right: float, mask: np.ndarray | None = None):
        return _strip(track, left, right, ROAD_Z_M, step=1, mask=mask)

    asphalt = [strip(half, edge + w), strip(edge - w, w), strip(w, -w, ~dash), strip(-w, -edge + w),
               strip(-edge - w, -half)]
    ids = [meshes.body(*_merge(asphalt), ASPHALT_RGBA),
           meshes.body(*_merge([strip(edge + w, edge - w), strip(-edge + w, -edge - w)]), MARKING_RGBA),
           meshes.body(*strip(w, -w, dash), CENTRE_RGBA)]
    ids += _posts(meshes, track)
    if len(track.cones_xy):
        ids += _cones(meshes, track)
    return ids


def _batch(meshes: _MeshFolder, visual: int, positions: np.ndarray) -> list[int]:
    return list(p.createMultiBody(0, -1, visual, batchPositions=positions.tolist(), physicsClientId=meshes.client))


def _posts(meshes: _MeshFolder, track: Track) -> list[int]:
    """White posts with a black band every POST_EVERY_M metres, both sides of the road."""
    s = np.arange(0.0, track.length_m, POST_EVERY_M)
    out = track.road_width_m / 2 + POST_OUT_M
    base = []
    for side in (1.0, -1.0):
        h = np.interp(s, track.s_m, track.heading_rad)
        xy = np.column_stack([np.interp(s, track.s_m, track.xyz[:, k]) for k in (0, 1)])
        xy += side * out * np.column_stack([-pm.sin(h), pm.cos(h)])
        z = np.interp(s, track.s_m, track.xyz[:, 2]) + (float(track.surface_rise_m(side * out)) if has_height(track)
                                                         else GROUND_VISUAL_Z_M)
        base.append(np.column_stack([xy, z]))
    base = np.vstack(base)
    body_h, band_h = 0.75 * POST_HEIGHT_M, 0.25 * POST_HEIGHT_M
    white = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.05, 0.05, body_h / 2], rgbaColor=POST_RGBA,
                                physicsClientId=meshes.client)
    band = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.05, 0.05, band_h / 2], rgbaColor=POST_BAND_RGBA,
                               physicsClientId=meshes.client)
    return (_batch(meshes, white, base + [0, 0, body_h / 2])
            + _batch(meshes, band, base + [0, 0, body_h + band_h / 2]))


def _cones(meshes: _MeshFolder, track: Track) -> list[int]:
    """Traffic cones: orange body, white band, dark square foot; one batch of bodies per part."""
    r, h, z0 = CONE_BASE_RADIUS_M, CONE_HEIGHT_M, 0.03

    def radius(z: float) -> float:
        return r - 0.8 * r * (z - z0) / (h - z0)

    body = _frustum(r, radius(h), z0, h)
    band = _frustum(radius(0.45 * h) + 0.004, radius(0.62 * h) + 0.004, 0.45 * h, 0.62 * h)
    foot = np.array([[-1, -1, z0], [1, -1, z0], [1, 1, z0], [-1, 1, z0]]) * [1.25 * r, 1.25 * r, 1]
    parts = [meshes.visual(body[0], body[1], CONE_RGBA, body[2]),
             meshes.visual(band[0], band[1], CONE_BAND_RGBA, band[2]),
             meshes.visual(foot, np.array([0, 1, 2, 0, 2, 3], np.int32), CONE_BASE_RGBA)]
    nearest = np.argmin((track.xyz[None, :, 0] - track.cones_xy[:, :1]) ** 2
                        + (track.xyz[None, :, 1] - track.cones_xy[:, 1:]) ** 2, axis=1)
    positions = np.column_stack([track.cones_xy, track.xyz[nearest, 2] + ROAD_Z_M])
    return [i for vis in parts for i in _batch(meshes, vis, positions)]


def add_reference_path(client: int, track: Track, rgba, width_m: float = 0.2) -> int:
    """Draw the reference path as a solid line over the road's centre line (the renderer's overlay layout)."""
    with tempfile.TemporaryDirectory(prefix="simcar-path-") as folder:
        return _MeshFolder(client, folder).body(*_strip(track, width_m / 2, -width_m / 2, ROAD_Z_M + 0.04,
                                                        step=1), rgba)
