"""Render what the virtual flume's cameras see, with the exact ground truth.

Each projected dot lands on the surface at a known 3D point; each camera images it as a pixel-integrated
Gaussian spot (flux × ∫∫ over the pixel area, so centroids are unbiased), on a background with an
illumination gradient, plus Gaussian sensor noise, optional dust (dark blobs), bubbles (bright specks),
saturated glare patches and defocus.  Pixel centres are at integer coordinates, origin top-left.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.special import erf
from tankside.pipeline.stereo.camera import Camera
from tankside.pipeline.types import Array

from ..types import Image
from .scene import FlumeScene
from .surfaces import RegularWave, Surface


@dataclass
class Optics:
    """Image formation settings shared by both cameras (DN = digital number of an 8-bit sensor)."""

    peak_dn: float = 150.0
    spot_mm: float = 0.45
    blur_px: float = 0.9
    defocus_px: float = 0.0
    background_dn: tuple[float, float, float] = (18.0, 22.0, 10.0)  # offset, +x gradient, +y gradient
    illumination: tuple[float, float] = (1.0, 0.30)  # centre level, fall-off at the corners
    noise_dn: float = 2.0
    bit_depth: int = 8
    dust: int = 0
    bubbles: int = 0
    glare: int = 0


@dataclass
class Frame:
    """One rendered instant: images per camera and the truth."""

    images: list[Image]
    points: Array  # (rows, cols, 3) world mm where each dot hit the surface
    visible: NDArray[np.bool_]  # (n_cams, rows, cols): dot inside the image and clear of dust, specks, glare
    uv: Array  # (n_cams, rows, cols, 2) exact pixel position of each dot centre
    t: float = 0.0
    in_view: NDArray[np.bool_] | None = None  # (n_cams, rows, cols): dot projected and inside the image


@dataclass
class FlumeRenderer:
    """Render frames of ``surface`` in ``scene``.  ``seed`` fixes the noise, dust and glare."""

    scene: FlumeScene = field(default_factory=FlumeScene)
    surface: Surface = field(default_factory=RegularWave)
    optics: Optics = field(default_factory=Optics)
    seed: int = 0

    def __post_init__(self) -> None:
        self.rig = self.scene.rig()
        self._rng = np.random.default_rng(self.seed)
        self._static = [self._static_layers(cam, i) for i, cam in enumerate(self.rig.cameras)]

    # --- static layers: background, illumination, dust, glare -----------------------------------
    def _static_layers(self, cam: Camera, index: int) -> dict[str, Array]:
        assert cam.image_size is not None
        w, h = cam.image_size
        o = self.optics
        rng = np.random.default_rng(self.seed * 7919 + index)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        bg = o.background_dn[0] + o.background_dn[1] * xx / w + o.background_dn[2] * yy / h
        r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
        illum = o.illumination[0] * (1 - o.illumination[1] * np.clip(r2 / 2, 0, 1))
        transmit = np.ones((h, w), dtype=np.float32)
        blobs: list[tuple[float, float, float]] = []
        for _ in range(o.dust):
            cx, cy, rad = rng.uniform(0, w), rng.uniform(0, h), rng.uniform(2.0, 7.0)
            transmit *= 1 - 0.85 * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * rad**2))
            blobs.append((cx, cy, rad * 3))
        glare = np.zeros((h, w), dtype=np.float32)
        for _ in range(o.glare):
            cx, cy = rng.uniform(0.2 * w, 0.8 * w), rng.uniform(0.2 * h, 0.8 * h)
            a, b = rng.uniform(40, 90), rng.uniform(25, 60)
            glare += 600 * np.exp(-((((xx - cx) / a) ** 2 + ((yy - cy) / b) ** 2) ** 2))
            blobs.append((cx, cy, 2.5 * max(a, b)))
        bubbles = np.zeros((h, w), dtype=np.float32)
        for _ in range(o.bubbles):
            cx, cy, rad = rng.uniform(0, w), rng.uniform(0, h), rng.uniform(0.6, 4.0)
            bubbles += rng.uniform(60, 200) * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * rad**2))
            blobs.append((cx, cy, 3 * rad + 5))
        return {
            "base": (bg + glare + bubbles).astype(np.float32),
            "illum": illum.astype(np.float32),
            "transmit": transmit,
            "blobs": np.array(blobs, dtype=np.float64).reshape(-1, 3),
        }

    def spot_sigma_px(self, cam: Camera, points: Array) -> Array:
        """Spot standard deviation (px) per point: optics blur ⊕ defocus ⊕ the imaged spot size."""
        assert cam.K is not None
        f = cam.K[0, 0]
        s_geo = self.optics.spot_mm * f / cam.depth(points.reshape(-1, 3))
        return np.sqrt(self.optics.blur_px**2 + self.optics.defocus_px**2 + s_geo**2)

    # --- rendering ---------------------------------------------------------------------------
    def render(self, t: float) -> Frame:
        """Render both cameras at time ``t`` (s)."""
        return self.render_points(self.scene.intersect(self.surface, t), self.scene.projector.present(), t)

    def render_points(self, pts: Array, present: NDArray[np.bool_] | None = None, t: float = 0.0) -> Frame:
        """Render spots at arbitrary world points ``pts`` (rows, cols, 3) mm, e.g. a calibration plate's dots."""
        rows, cols = pts.shape[:2]
        if present is None:
            present = np.ones((rows, cols), dtype=bool)
        images, vis, uvs, views = [], [], [], []
        for i, cam in enumerate(self.rig.cameras):
            uv = cam.project(pts.reshape(-1, 3))
            sig = self.spot_sigma_px(cam, pts)
            img, ok, view = self._render_camera(i, cam, uv, sig, present.ravel())
            images.append(img)
            vis.append(ok.reshape(rows, cols))
            views.append(view.reshape(rows, cols))
            uvs.append(uv.reshape(rows, cols, 2))
        return Frame(images=images, points=pts, visible=np.array(vis), uv=np.array(uvs), t=t, in_view=np.array(views))

    def _render_camera(
        self, index: int, cam: Camera, uv: Array, sigma: Array, present: NDArray[np.bool_]
    ) -> tuple[Image, NDArray[np.bool_], NDArray[np.bool_]]:
        assert cam.image_size is not None
        w, h = cam.image_size
        layers = self._static[index]
        o = self.optics
        half = int(np.ceil(4 * sigma.max())) + 1
        n = np.arange(-half, half + 1)
        margin = 4 * sigma + 1
        inside = (
            (uv[:, 0] >= margin) & (uv[:, 0] <= w - 1 - margin) & (uv[:, 1] >= margin) & (uv[:, 1] <= h - 1 - margin)
        )
        keep = present & np.all(np.isfinite(uv), axis=1) & (uv[:, 0] > -half) & (uv[:, 0] < w + half)
        keep &= (uv[:, 1] > -half) & (uv[:, 1] < h + half)
        u, v, s = uv[keep, 0], uv[keep, 1], sigma[keep]
        xi, yi = np.round(u).astype(np.int64), np.round(v).astype(np.int64)
        px = xi[:, None] + n  # (N, W)
        py = yi[:, None] + n
        sq2 = np.sqrt(2.0) * s[:, None]
        ex = 0.5 * (erf((px + 0.5 - u[:, None]) / sq2) - erf((px - 0.5 - u[:, None]) / sq2))
        ey = 0.5 * (erf((py + 0.5 - v[:, None]) / sq2) - erf((py - 0.5 - v[:, None]) / sq2))
        flux = o.peak_dn * 2 * np.pi * s**2
        patch = flux[:, None, None] * ey[:, :, None] * ex[:, None, :]
        X = np.broadcast_to(px[:, None, :], patch.shape)
        Y = np.broadcast_to(py[:, :, None], patch.shape)
        ok = (X >= 0) & (X < w) & (Y >= 0) & (Y < h)
        flat = (Y[ok] * w + X[ok]).astype(np.int64)
        dots = np.bincount(flat, weights=patch[ok], minlength=w * h).reshape(h, w).astype(np.float32)
        img = layers["base"] + dots * layers["illum"]
        img *= layers["transmit"]
        if o.noise_dn > 0:
            img += self._rng.standard_normal((h, w), dtype=np.float32) * np.float32(o.noise_dn)
        vmax = 2**o.bit_depth - 1
        scale = 1.0 if o.bit_depth == 8 else vmax / 255.0
        out = np.clip(np.rint(img * scale), 0, vmax).astype(np.uint8 if o.bit_depth == 8 else np.uint16)
        in_view = present & inside
        visible = in_view.copy()
        blobs = layers["blobs"]
        if len(blobs):
            d2 = (uv[:, None, 0] - blobs[None, :, 0]) ** 2 + (uv[:, None, 1] - blobs[None, :, 1]) ** 2
            visible &= ~np.any(d2 < blobs[None, :, 2] ** 2, axis=1)
        return out, visible, in_view

    def frames(self, n: int, fps: float = 100.0, t0: float = 0.0) -> list[Frame]:
        """Render ``n`` frames at ``fps`` starting at ``t0`` (held in memory: use for tests and benchmarks)."""
        return [self.render(t0 + i / fps) for i in range(n)]
