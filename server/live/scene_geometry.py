"""Geometry for the 3D view: the simulated rig's cameras, tank edges, surface meshes, colours.

World frame mm (X along the flume, Y across, Z up, still water Z = 0).  The viser scene is in
metres (:data:`M_PER_MM`), which suits its default camera and grid.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.stereo.camera import StereoRig, camera_from_krt, look_at
from tankside.server.config import RigConfig

M_PER_MM = 1e-3
Array = NDArray[np.float64]


def measurement_centre(cfg: RigConfig) -> Array:
    """Centre of the measured patch (mm): half-way down the tank, on the centre line, at Z = 0."""
    return np.array([cfg.tank.length_mm / 2.0, 0.0, 0.0])


def sim_rig(cfg: RigConfig, height_mm: float = 1200.0, baseline_mm: float = 500.0) -> StereoRig:
    """Two cameras ``height_mm`` above still water, ``baseline_mm`` apart along X, aimed at the patch."""
    c = measurement_centre(cfg)
    cams = []
    for i, cc in enumerate(cfg.cameras[:2]):
        side = -0.5 if i == 0 else 0.5
        eye = c + np.array([side * baseline_mm, -150.0, height_mm])
        R, t = look_at(eye, c, up=np.array([1.0, 0.0, 0.0]))
        f = 1.2 * cc.width_px
        K = np.array([[f, 0, (cc.width_px - 1) / 2], [0, f, (cc.height_px - 1) / 2], [0, 0, 1]])
        cams.append(camera_from_krt(K, R, t, image_size=(cc.width_px, cc.height_px), name=cc.name))
    return StereoRig(cams)


def tank_edges(cfg: RigConfig) -> Array:
    """The tank's 12 edges as line segments (12, 2, 3) in mm; the floor is at Z = −water depth."""
    L, W = cfg.tank.length_mm, cfg.tank.width_mm
    z0, z1 = -cfg.tank.water_depth_mm, cfg.tank.depth_mm - cfg.tank.water_depth_mm
    corners = np.array([[x, y, z] for z in (z0, z1) for y in (-W / 2, W / 2) for x in (0.0, L)])
    pairs = [(0, 1), (2, 3), (0, 2), (1, 3), (4, 5), (6, 7), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)]
    return np.array([[corners[a], corners[b]] for a, b in pairs])


def waterline(cfg: RigConfig) -> Array:
    """The still-water line around the tank walls (4, 2, 3) mm."""
    L, W = cfg.tank.length_mm, cfg.tank.width_mm
    c = np.array([[0, -W / 2, 0], [L, -W / 2, 0], [L, W / 2, 0], [0, W / 2, 0]], dtype=np.float64)
    return np.array([[c[i], c[(i + 1) % 4]] for i in range(4)])


def grid_mesh(x: Array, y: Array, z: Array) -> tuple[Array, NDArray[np.uint32], NDArray[np.bool_]]:
    """Triangulate a (rows, cols) grid surface.

    Returns vertices (rows*cols, 3) mm (NaN replaced by 0), faces (F, 3) — two triangles per grid
    cell, only where all of the triangle's corners are finite — and the finite mask (rows*cols,).
    """
    x, y, z = (np.asarray(a, dtype=np.float64) for a in (x, y, z))
    rows, cols = z.shape
    v = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    ok = np.all(np.isfinite(v), axis=1)
    v = np.where(ok[:, None], v, 0.0)
    idx = np.arange(rows * cols).reshape(rows, cols)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    tris = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])
    keep = ok[tris].all(axis=1)
    return v, tris[keep].astype(np.uint32), ok


def colours(values: Array, limit: float, cmap: str = "coolwarm") -> NDArray[np.uint8]:
    """RGBA (N, 4) uint8 for ``values`` on a colour map spanning ``[-limit, +limit]`` (NaN grey)."""
    import matplotlib

    vals = np.asarray(values, dtype=np.float64).ravel()
    t = np.clip((vals + limit) / (2 * limit), 0.0, 1.0)
    rgba = np.asarray(matplotlib.colormaps[cmap](np.nan_to_num(t, nan=0.5)) * 255, dtype=np.uint8)
    rgba[~np.isfinite(vals)] = (128, 128, 128, 255)
    return rgba


def symmetric_limit(values: Array, floor: float = 1.0) -> float:
    """Colour-scale half-range: the largest finite |value|, at least ``floor``."""
    v = np.asarray(values, dtype=np.float64)
    finite = v[np.isfinite(v)]
    return max(float(np.max(np.abs(finite))) if finite.size else 0.0, floor)
