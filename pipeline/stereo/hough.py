"""Baseline dot detector: OpenCV's circular Hough transform, the thesis' method (§2.6, eq. 2.34–2.36).

Kept for comparison in ``tankside bench reconstruct``: circles from ``cv2.HoughCircles`` on the whole
frame, then the thesis' radius-consistency rule (±20 % of the mean radius).  Centres come from the
Hough accumulator, so their precision is limited to a fraction of a pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from tankside.pipeline.errors import DetectionError
from tankside.pipeline.types import Array, Image


@dataclass(frozen=True)
class HoughConfig:
    """``cv2.HoughCircles`` settings (HOUGH_GRADIENT): radii in px, accumulator resolution ``dp``,
    ``param1`` the Canny high threshold, ``param2`` the accumulator threshold (tuned on the virtual
    flume's default scene for the most dots found)."""

    min_radius_px: int = 1
    max_radius_px: int = 5
    min_dist_px: float = 10.0
    dp: float = 1.0
    param1: float = 30.0
    param2: float = 4.0
    blur_px: int = 3
    radius_tolerance: float = 0.2


def hough_dots(image: Image, cfg: HoughConfig = HoughConfig()) -> Array:
    """Dot centres (N, 2) px found by the circular Hough transform after the thesis' radius check."""
    if image.ndim != 2:
        raise DetectionError(f"image must be 2-D (H, W), got shape {image.shape}")
    img8 = image if image.dtype == np.uint8 else cv2.convertScaleAbs(image, alpha=255.0 / 65535.0)
    if cfg.blur_px > 1:
        img8 = cv2.GaussianBlur(img8, (cfg.blur_px | 1, cfg.blur_px | 1), 0)
    circles = cv2.HoughCircles(
        img8,
        cv2.HOUGH_GRADIENT,
        dp=cfg.dp,
        minDist=cfg.min_dist_px,
        param1=cfg.param1,
        param2=cfg.param2,
        minRadius=cfg.min_radius_px,
        maxRadius=cfg.max_radius_px,
    )
    if circles is None:
        return np.zeros((0, 2))
    c = circles.reshape(-1, 3).astype(np.float64)
    r_mean = c[:, 2].mean()
    keep = np.abs(c[:, 2] - r_mean) <= cfg.radius_tolerance * r_mean
    return np.asarray(c[keep, :2], dtype=np.float64)
