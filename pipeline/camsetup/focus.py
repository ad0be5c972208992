"""Focus assistance (thesis §2.2.3): variance of the Laplacian (eq. 2.13) and Sobel focus peaking (eq. 2.14).

``focus_metric(img)`` = Var(∇²I) over the frame or an ROI, ``I`` in the image's own DN.  For speed on
full sensors, ``downsample=k`` averages k×k blocks first (cv2.INTER_AREA): the value then describes
the k-times coarser image — compare values only at the same ``downsample`` and ROI.

``sobel_magnitude(img)`` is E = sqrt((∂I/∂x)² + (∂I/∂y)²) with OpenCV's 3×3 Sobel kernels (a step of
height h gives E = 4h on the two pixels either side of the edge); ``peaking_overlay`` paints pixels
with E above a threshold red over the grey image.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.errors import PipelineError

Roi = tuple[int, int, int, int]  # x, y, width, height (px, origin top-left)


class FocusError(PipelineError):
    """Bad image or ROI for a focus computation."""


def _gray32(image: NDArray[np.generic], roi: Roi | None = None) -> NDArray[np.float32]:
    img = np.asarray(image)
    if img.ndim != 2:
        raise FocusError(f"image must be 2-D (H, W), got shape {img.shape}")
    if roi is not None:
        x, y, w, h = (int(v) for v in roi)
        H, W = img.shape
        if w < 3 or h < 3 or x < 0 or y < 0 or x + w > W or y + h > H:
            raise FocusError(f"ROI x={x} y={y} {w}x{h} px does not fit in the {W}x{H} px image (min 3x3 px)")
        img = img[y : y + h, x : x + w]
    return img.astype(np.float32, copy=False)


def focus_metric(image: NDArray[np.generic], roi: Roi | None = None, downsample: int = 1) -> float:
    """Variance of the Laplacian (eq. 2.13) of ``image`` (H, W) in ``roi``, after ``downsample``×``downsample``
    block averaging; DN² (image units squared)."""
    g = _gray32(image, roi)
    if downsample < 1:
        raise FocusError(f"downsample {downsample} must be at least 1")
    if downsample > 1:
        h, w = g.shape[0] // downsample, g.shape[1] // downsample
        if h < 3 or w < 3:
            raise FocusError(f"downsample {downsample} leaves {w}x{h} px, below 3x3 px")
        g = np.asarray(cv2.resize(g, (w, h), interpolation=cv2.INTER_AREA), dtype=np.float32)
    lap = cv2.Laplacian(g, cv2.CV_32F, ksize=1)
    _, std = cv2.meanStdDev(lap)
    return float(std[0, 0] ** 2)


def sobel_magnitude(image: NDArray[np.generic]) -> NDArray[np.float32]:
    """E (eq. 2.14) for ``image`` (H, W): float32 (H, W), DN per pixel, reflected borders."""
    g = _gray32(image)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    return np.asarray(cv2.magnitude(gx, gy), dtype=np.float32)


def _sobel_squared(image: NDArray[np.generic]) -> NDArray[np.float32]:
    """E² (eq. 2.14 squared) for ``image`` (H, W): float32, exact for 8-bit images (integer gradients)."""
    g = _gray32(image)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    return np.asarray(cv2.add(cv2.multiply(gx, gx), cv2.multiply(gy, gy)), dtype=np.float32)


def _peaking_mask8(image: NDArray[np.generic], threshold: float) -> NDArray[np.uint8]:
    """(H, W) uint8 255 where E > ``threshold``, compared as E² > threshold² (no square root, whose fast
    float32 approximation in ``cv2.magnitude`` misjudges pixels right at the threshold)."""
    if threshold < 0:
        return np.full(np.shape(image), 255, np.uint8)
    _, m = cv2.threshold(_sobel_squared(image), float(threshold) ** 2, 255.0, cv2.THRESH_BINARY)
    return np.asarray(m, dtype=np.uint8)


def peaking_mask(image: NDArray[np.generic], threshold: float) -> NDArray[np.bool_]:
    """(H, W) True where the Sobel magnitude exceeds ``threshold`` (DN per pixel)."""
    return np.asarray(_peaking_mask8(image, threshold) > 0)


def to_display8(image: NDArray[np.generic]) -> NDArray[np.uint8]:
    """uint8 view of an 8-bit or 12/16-bit image (12-bit data scaled by 1/16)."""
    img = np.asarray(image)
    if img.dtype == np.uint8:
        return img
    return np.asarray(np.clip(img.astype(np.float32) / 16.0, 0, 255), dtype=np.uint8)


def peaking_overlay(
    image: NDArray[np.generic], threshold: float, color_bgr: tuple[int, int, int] = (0, 0, 255)
) -> NDArray[np.uint8]:
    """BGR (H, W, 3) uint8: the grey image with pixels of Sobel magnitude above ``threshold`` painted
    ``color_bgr`` (red by default, OpenCV channel order).

    Exactly the pixels of :func:`peaking_mask`, painted with
    OpenCV bitwise operations per channel: no boolean fancy indexing, which costs more than the Sobel itself
    on a 1024 px preview.
    """
    gray = to_display8(image)
    mask = _peaking_mask8(image, threshold)
    keep = cv2.bitwise_and(gray, cv2.bitwise_not(mask))
    chans = [keep if c == 0 else cv2.bitwise_or(keep, cv2.bitwise_and(mask, np.full_like(mask, c))) for c in color_bgr]
    return np.asarray(cv2.merge(chans), dtype=np.uint8)


@dataclass
class FocusHistory:
    """The last ``size`` focus values of one camera and the best seen since :meth:`reset`."""

    size: int = 300
    values: deque[tuple[float, float]] = field(default_factory=deque)  # (t_s, metric)
    best: float = 0.0

    def add(self, t_s: float, value: float) -> None:
        self.values.append((t_s, value))
        while len(self.values) > self.size:
            self.values.popleft()
        self.best = max(self.best, value)

    def reset(self) -> None:
        self.values.clear()
        self.best = 0.0
