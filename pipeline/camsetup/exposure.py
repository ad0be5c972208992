"""Exposure and gain assistance: histogram, saturated fraction, and a suggested exposure.

The sensor is linear, so the level of a chosen percentile scales with exposure × linear gain.
``suggest_exposure`` scales the exposure so the ``percentile`` lands at ``target`` × full scale; while
pixels are saturated the true level is unknown, so it suggests at most half the present exposure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.errors import PipelineError


class ExposureError(PipelineError):
    """Bad image or target for the exposure assistant."""


def full_scale(image: NDArray[np.generic], bit_depth: int | None = None) -> int:
    """Largest value of the pixel format: 255 for uint8, 2**bit_depth − 1 otherwise (default 12 bits)."""
    if np.asarray(image).dtype == np.uint8:
        return 255
    return (1 << (bit_depth or 12)) - 1


def histogram(image: NDArray[np.generic], bins: int = 256, bit_depth: int | None = None) -> NDArray[np.int64]:
    """Counts in ``bins`` equal bins over ``[0, full scale]``; shape (bins,)."""
    fs = full_scale(image, bit_depth)
    img = np.asarray(image)
    idx = (img.astype(np.int64) * bins) // (fs + 1)
    return np.bincount(np.clip(idx, 0, bins - 1).ravel(), minlength=bins).astype(np.int64)


def saturated_fraction(image: NDArray[np.generic], bit_depth: int | None = None) -> float:
    """Fraction (0..1) of pixels at full scale."""
    img = np.asarray(image)
    return float(np.count_nonzero(img >= full_scale(img, bit_depth))) / max(img.size, 1)


@dataclass(frozen=True)
class ExposureAdvice:
    """``suggested_us`` (clipped to ``[min_us, max_us]``), the measured level (fraction of full scale)."""

    suggested_us: float
    level: float
    saturated: float
    warning: str


def suggest_exposure(
    image: NDArray[np.generic],
    exposure_us: float,
    target: float = 0.8,
    percentile: float = 99.5,
    min_us: float = 1.0,
    max_us: float = 1e6,
    saturation_warn: float = 0.005,
    bit_depth: int | None = None,
) -> ExposureAdvice:
    """Exposure (µs) that brings the ``percentile`` level to ``target`` of full scale."""
    if not 0 < target <= 1:
        raise ExposureError(f"target level {target} must be in (0, 1] of full scale")
    if exposure_us <= 0:
        raise ExposureError(f"exposure {exposure_us} µs must be positive")
    fs = full_scale(image, bit_depth)
    img = np.asarray(image)
    level = float(np.percentile(img, percentile)) / fs
    sat = saturated_fraction(img, bit_depth)
    if sat > saturation_warn or level >= 1.0:
        suggested = exposure_us * min(0.5, target / max(level, 1e-9))
    else:
        suggested = exposure_us * target / max(level, 1.0 / fs)
    warning = ""
    if sat > saturation_warn:
        warning = f"{100 * sat:.2f} % of pixels saturated (warning above {100 * saturation_warn:.2f} %)"
    return ExposureAdvice(float(np.clip(suggested, min_us, max_us)), level, sat, warning)
