"""Calibration targets seen by the virtual flume's cameras: checkerboards at chosen poses."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.stereo.camera import Camera
from tankside.pipeline.types import Array


def board_pose(
    tilt_x_deg: float, tilt_y_deg: float, yaw_deg: float, center_mm: tuple[float, float, float]
) -> tuple[Array, Array]:
    """Rotation (3, 3) board → world and the world position (3,) of the board's origin (its first inner corner)."""
    ax, ay, az = np.deg2rad([tilt_x_deg, tilt_y_deg, yaw_deg])
    Rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    Ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    Rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx, np.asarray(center_mm, dtype=np.float64)


def render_checkerboard(
    cam: Camera,
    R: Array,
    origin_mm: Array,
    board: tuple[int, int],
    square_mm: float,
    noise_dn: float = 1.0,
    seed: int = 0,
    supersample: int = 3,
) -> NDArray[np.uint8]:
    """Image (H, W) uint8 of a checkerboard with ``board`` = (cols, rows) inner corners, square ``square_mm``,
    whose first inner corner sits at ``origin_mm`` and whose plane axes are R[:, 0], R[:, 1] (world).

    Rendered at ``supersample``× resolution and area-averaged, so edges are pixel-integrated.
    """
    assert cam.image_size is not None
    w, h = cam.image_size
    cols, rows = board
    ppm = 4.0  # texture pixels per mm
    nx, ny = cols + 1, rows + 1  # squares
    margin = square_mm  # white border
    tw, th = int((nx * square_mm + 2 * margin) * ppm), int((ny * square_mm + 2 * margin) * ppm)
    yy, xx = np.mgrid[0:th, 0:tw]
    bx = (xx + 0.5) / ppm - margin
    by = (yy + 0.5) / ppm - margin
    inside = (bx >= 0) & (bx < nx * square_mm) & (by >= 0) & (by < ny * square_mm)
    dark = ((np.floor(bx / square_mm) + np.floor(by / square_mm)) % 2 == 0) & inside
    tex = np.where(dark, 30, 220).astype(np.uint8)
    # texture pixel → board coordinates (mm) with the first inner corner at (0, 0)
    A = np.array(
        [[1 / ppm, 0, 0.5 / ppm - margin - square_mm], [0, 1 / ppm, 0.5 / ppm - margin - square_mm], [0, 0, 1]]
    )
    P = cam.P
    Hb = np.column_stack([P[:, :3] @ R[:, 0], P[:, :3] @ R[:, 1], P[:, :3] @ origin_mm + P[:, 3]])
    S = np.diag([supersample, supersample, 1.0])
    # destination pixel centres at integers: supersampled pixel (s·u + (s−1)/2)
    S[0, 2] = S[1, 2] = (supersample - 1) / 2
    H = S @ Hb @ A
    big = cv2.warpPerspective(tex, H, (w * supersample, h * supersample), flags=cv2.INTER_LINEAR, borderValue=(90,))
    img = np.asarray(cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA), dtype=np.float32)
    if noise_dn > 0:
        img += np.random.default_rng(seed).standard_normal(img.shape).astype(np.float32) * noise_dn
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
