"""Geometry of the virtual flume: a dot-grid projector and two pinhole cameras above the water.

The default scene follows the thesis' rig: two 2048×1536 cameras about 2 m from the water, a projector
throwing a 27 × 50 dot grid (about 12 mm pitch) onto the surface.  Everything is in world mm.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.stereo.camera import Camera, StereoRig, camera_from_krt, look_at
from tankside.pipeline.types import Array

from ..errors import FlumeError
from .surfaces import Surface


@dataclass
class Projector:
    """A pinhole dot projector: grid node (row, col) is the ray through projector pixel
    ``(u0 + (col − (cols−1)/2)·pitch_px, v0 + (row − (rows−1)/2)·pitch_px)``.

    ``roll_deg`` rotates the pattern in its own plane; position and target set the pose (tilt → keystone).
    """

    rows: int = 27
    cols: int = 50
    position_mm: tuple[float, float, float] = (-60.0, -40.0, 1500.0)
    target_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pitch_mm_at_target: float = 12.0
    roll_deg: float = 4.0
    missing: tuple[tuple[int, int], ...] = ()

    def rays(self) -> tuple[Array, Array]:
        """Ray origin (3,) and unit directions (rows, cols, 3) in world mm."""
        if self.rows < 2 or self.cols < 2:
            raise FlumeError(f"projector grid {self.rows}x{self.cols} must be at least 2x2 (rows x cols)")
        eye = np.asarray(self.position_mm, dtype=np.float64)
        R, _ = look_at(eye, np.asarray(self.target_mm), up=np.array([0.0, 1.0, 0.0]))
        dist = float(np.linalg.norm(np.asarray(self.target_mm) - eye))
        pitch = self.pitch_mm_at_target / dist  # normalised image units per node
        r, c = np.mgrid[0 : self.rows, 0 : self.cols].astype(np.float64)
        gx = (c - (self.cols - 1) / 2) * pitch
        gy = -(r - (self.rows - 1) / 2) * pitch  # row 0 at −Y: camera y points to −Y with up = +Y
        a = np.deg2rad(self.roll_deg)
        x = np.cos(a) * gx - np.sin(a) * gy
        y = np.sin(a) * gx + np.cos(a) * gy
        d_cam = np.stack([x, y, np.ones_like(x)], axis=-1)
        d = d_cam @ R  # camera → world (R is world → camera)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return eye, d

    def present(self) -> NDArray[np.bool_]:
        """(rows, cols) True where the pattern has a dot (``missing`` nodes are dark)."""
        m = np.ones((self.rows, self.cols), dtype=bool)
        for r, c in self.missing:
            m[r, c] = False
        return m


@dataclass
class CameraSpec:
    """One camera: position, look-at target, focal length (px), image size, optional distortion."""

    position_mm: tuple[float, float, float]
    target_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    focal_px: float = 5000.0
    image_size: tuple[int, int] = (2048, 1536)
    roll_deg: float = 0.0
    dist: tuple[float, ...] | None = None

    def camera(self, name: str) -> Camera:
        w, h = self.image_size
        K = np.array([[self.focal_px, 0, (w - 1) / 2], [0, self.focal_px, (h - 1) / 2], [0, 0, 1.0]])
        R, t = look_at(np.asarray(self.position_mm), np.asarray(self.target_mm), up=np.array([0.0, 1.0, 0.0]))
        if self.roll_deg:
            a = np.deg2rad(self.roll_deg)
            Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
            R, t = Rz @ R, Rz @ t
        dist = None if self.dist is None else np.asarray(self.dist, dtype=np.float64)
        return camera_from_krt(K, R, t, dist=dist, image_size=(w, h), name=name)


def _default_cameras() -> list[CameraSpec]:
    return [
        CameraSpec(position_mm=(-150.0, -400.0, 1950.0)),
        CameraSpec(position_mm=(-150.0, 400.0, 1950.0)),
    ]


@dataclass
class FlumeScene:
    """The whole virtual rig.  ``rig()`` gives the exact calibration; ``intersect()`` the ground truth."""

    projector: Projector = field(default_factory=Projector)
    cameras: list[CameraSpec] = field(default_factory=_default_cameras)

    def rig(self) -> StereoRig:
        return StereoRig([spec.camera(f"cam{i}") for i, spec in enumerate(self.cameras)])

    def intersect(self, surface: Surface, t: float, iterations: int = 8) -> Array:
        """Where each projector ray meets the surface at time t: (rows, cols, 3) world mm.

        Fixed-point iteration on the ray parameter; converges for surface slopes well below the
        ray's steepness (all lab waves).
        """
        o, d = self.projector.rays()
        s = (0.0 - o[2]) / d[..., 2]
        for _ in range(iterations):
            p = o + s[..., None] * d
            z = surface(p[..., 0], p[..., 1], t)
            s = (z - o[2]) / d[..., 2]
        return np.asarray(o + s[..., None] * d, dtype=np.float64)
