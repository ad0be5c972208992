"""Geometry for the 3D view: the rig's frame, tank, measured region, meshes, colours.

World frame mm (X along the flume away from the wavemaker, Y across, Z up, still water Z = 0): the frame the
recordings reconstruct in.  On the simulated rig that is the virtual flume's frame (:mod:`tankside.sessions.
recording.sim_rig`): the measured patch is centred on x = 0 and the wavemaker's face is at
:data:`~tankside.sessions.recording.sim_rig.WAVEMAKER_X_MM`, so the tank is drawn from there.  The viser scene
is in metres (:data:`M_PER_MM`), which suits its default camera and grid.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.stereo.camera import StereoRig
from tankside.pipeline.types import Array
from tankside.server.config import RigConfig
from tankside.sessions.recording.sim_rig import PROBE_POSITIONS_MM, WAVEMAKER_X_MM, SimRigSpec

M_PER_MM = 1e-3


def sim_rig(cfg: RigConfig) -> StereoRig:
    """The simulated rig's two cameras: the ones the recordings use (:class:`SimRigSpec`), named as the config's
    cameras, so the 3D view draws them where the recorded surfaces lie (one rig)."""
    rig = SimRigSpec().scene().rig()
    for cam, cc in zip(rig.cameras, cfg.cameras, strict=False):
        cam.name = cc.name
    return rig


def measured_region(rig: StereoRig | None, z0_mm: float = 0.0) -> Array:
    """The part of the still-water plane every camera sees: (2, 2) [[x_min, y_min], [x_max, y_max]] mm — the
    overlap of the cameras' footprints on Z = ``z0_mm`` (image corners back-projected), as a box.  Without a
    rig, the simulated rig's."""
    rig = rig or SimRigSpec().scene().rig()
    lo, hi = np.full(2, -np.inf), np.full(2, np.inf)
    for cam in rig.cameras:
        K = cam.decompose()[0]
        w, h = cam.image_size or (2 * K[0, 2] + 1, 2 * K[1, 2] + 1)
        uv = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], dtype=np.float64)
        xy = cam.pixels_to_plane(uv, z0_mm)
        lo, hi = np.maximum(lo, xy.min(axis=0)), np.minimum(hi, xy.max(axis=0))
    if np.any(hi <= lo):  # the cameras do not overlap on the plane: frame the union's centre instead
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    return np.array([lo, hi])


def probe_positions() -> Array:
    """Where the (simulated) wave probes stand: (N, 2) x, y mm."""
    return np.asarray(PROBE_POSITIONS_MM, dtype=np.float64)


def tank_edges(cfg: RigConfig, x0_mm: float = WAVEMAKER_X_MM) -> Array:
    """The tank's 12 edges as line segments (12, 2, 3) in mm, from the wavemaker's end at x = ``x0_mm``; the
    floor is at Z = −water depth."""
    L, W = cfg.tank.length_mm, cfg.tank.width_mm
    z0, z1 = -cfg.tank.water_depth_mm, cfg.tank.depth_mm - cfg.tank.water_depth_mm
    corners = np.array([[x, y, z] for z in (z0, z1) for y in (-W / 2, W / 2) for x in (x0_mm, x0_mm + L)])
    pairs = [(0, 1), (2, 3), (0, 2), (1, 3), (4, 5), (6, 7), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)]
    return np.array([[corners[a], corners[b]] for a, b in pairs])


def waterline(cfg: RigConfig, x0_mm: float = WAVEMAKER_X_MM) -> Array:
    """The still-water line around the tank walls (4, 2, 3) mm."""
    L, W = cfg.tank.length_mm, cfg.tank.width_mm
    x1 = x0_mm + L
    c = np.array([[x0_mm, -W / 2, 0], [x1, -W / 2, 0], [x1, W / 2, 0], [x0_mm, W / 2, 0]], dtype=np.float64)
    return np.array([[c[i], c[(i + 1) % 4]] for i in range(4)])


def box_outline(box: Array, z_mm: float = 0.0) -> Array:
    """A rectangle [[x0, y0], [x1, y1]] mm as 4 line segments (4, 2, 3) at height ``z_mm``."""
    (x0, y0), (x1, y1) = np.asarray(box, dtype=np.float64)
    c = np.array([[x0, y0, z_mm], [x1, y0, z_mm], [x1, y1, z_mm], [x0, y1, z_mm]])
    return np.array([[c[i], c[(i + 1) % 4]] for i in range(4)])


def framing(region: Array, fov_rad: float = np.deg2rad(50.0)) -> tuple[Array, Array]:
    """A camera pose (position, look-at) in mm that shows the whole ``region`` box from above the wavemaker's
    side, at an angle, with a margin."""
    (x0, y0), (x1, y1) = np.asarray(region, dtype=np.float64)
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    span = float(max(x1 - x0, y1 - y0, 1.0))
    dist = 1.25 * span / (2 * np.tan(fov_rad / 2)) + span / 2
    direction = np.array([-0.35, -0.75, 0.9])
    return centre + dist * direction / np.linalg.norm(direction), centre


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


def colours(values: Array, limit: float, cmap: str = "coolwarm", lo: float | None = None) -> NDArray[np.uint8]:
    """RGBA (N, 4) uint8 for ``values`` on a colour map spanning ``[-limit, +limit]`` (or ``[lo, limit]``; NaN
    grey)."""
    import matplotlib

    vals = np.asarray(values, dtype=np.float64).ravel()
    low = -limit if lo is None else lo
    t = np.clip((vals - low) / max(limit - low, 1e-300), 0.0, 1.0)
    rgba = np.asarray(matplotlib.colormaps[cmap](np.nan_to_num(t, nan=0.5)) * 255, dtype=np.uint8)
    rgba[~np.isfinite(vals)] = (128, 128, 128, 255)
    return rgba


def symmetric_limit(values: Array, floor: float = 1.0) -> float:
    """Colour-scale half-range: the largest finite |value|, at least ``floor``."""
    v = np.asarray(values, dtype=np.float64)
    finite = v[np.isfinite(v)]
    return max(float(np.max(np.abs(finite))) if finite.size else 0.0, floor)
