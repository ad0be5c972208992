"""Decode the LED binary clock seen in a camera frame into a time (thesis §2.2.2 sync check).

The clock shows bits ``0 .. ms_bits−1`` = milliseconds within the second and the next ``s_bits`` =
seconds modulo ``2**s_bits``.  Each LED is sampled as the mean of a small disk at its pixel centre;
the on/off threshold is half-way between the darkest and brightest LED (so at least one LED must be
on and one off — every time but 0.000 s), and a contrast below ``min_contrast_dn`` is refused.

:func:`inter_camera_offset` compares two readings of the same trigger and returns the offset (s),
unwrapped over the seconds field's period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.errors import PipelineError
from tankside.pipeline.types import Array


class LedClockError(PipelineError):
    """The LED clock could not be read (off-image LEDs, no contrast, impossible millisecond value)."""


@dataclass(frozen=True)
class LedReading:
    """One decoded frame: ``time_s`` = seconds (mod ``2**s_bits``) + ms / 1000; ``levels`` per LED (DN)."""

    time_s: float
    seconds: int
    milliseconds: int
    bits: tuple[int, ...]
    levels: tuple[float, ...]
    threshold_dn: float
    margin_dn: float  # distance of the least certain LED from the threshold


def centres_in_roi(roi: tuple[float, float, float, float], n_leds: int) -> Array:
    """LED centres (n, 2) px evenly spaced along the long side of ``roi`` = (x, y, w, h), bit 0 first
    (at the left, or the top for a tall ROI)."""
    x, y, w, h = (float(v) for v in roi)
    k = (np.arange(n_leds) + 0.5) / n_leds
    if w >= h:
        return np.stack([x + k * w, np.full(n_leds, y + h / 2)], axis=1)
    return np.stack([np.full(n_leds, x + w / 2), y + k * h], axis=1)


def sample_levels(image: NDArray[np.generic], centres: Array, radius_px: float = 2.0) -> Array:
    """Mean image level (DN) in a disk of ``radius_px`` around each centre; image ``(H, W)``."""
    img = np.asarray(image)
    if img.ndim != 2:
        raise LedClockError(f"image must be 2-D (H, W), got shape {img.shape}")
    h, w = img.shape
    r = max(int(np.ceil(radius_px)), 0)
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    disk = dx**2 + dy**2 <= radius_px**2 + 1e-9
    out = np.empty(len(centres))
    for i, (u, v) in enumerate(np.asarray(centres, dtype=np.float64)):
        cu, cv = round(float(u)), round(float(v))
        if not (np.isfinite(u) and np.isfinite(v)) or cu - r < 0 or cv - r < 0 or cu + r >= w or cv + r >= h:
            raise LedClockError(f"LED {i} at ({u:.1f}, {v:.1f}) px is outside the {w}x{h} px image")
        out[i] = float(img[cv - r : cv + r + 1, cu - r : cu + r + 1][disk].mean())
    return out


def decode(
    image: NDArray[np.generic],
    centres: Array,
    ms_bits: int = 10,
    s_bits: int = 6,
    radius_px: float = 2.0,
    min_contrast_dn: float = 20.0,
) -> LedReading:
    """Decode the clock at LED ``centres`` (ms_bits + s_bits, 2) px in ``image`` (H, W)."""
    n = ms_bits + s_bits
    if len(centres) != n:
        raise LedClockError(f"{len(centres)} LED centres given, expected {n} (ms_bits + s_bits)")
    levels = sample_levels(image, centres, radius_px)
    lo, hi = float(levels.min()), float(levels.max())
    if hi - lo < min_contrast_dn:
        raise LedClockError(f"LED contrast {hi - lo:.1f} DN is below the minimum {min_contrast_dn:g} DN")
    thr = (lo + hi) / 2
    bits = (levels > thr).astype(np.int64)
    value = int(np.sum(bits << np.arange(n)))
    ms = value & ((1 << ms_bits) - 1)
    s = value >> ms_bits
    if ms > 999:
        raise LedClockError(f"decoded {ms} ms exceeds 999 ms: LEDs misplaced or changing during the exposure")
    return LedReading(
        time_s=s + ms / 1000.0,
        seconds=s,
        milliseconds=ms,
        bits=tuple(int(b) for b in bits),
        levels=tuple(float(v) for v in levels),
        threshold_dn=thr,
        margin_dn=float(np.min(np.abs(levels - thr))),
    )


def inter_camera_offset(a: LedReading, b: LedReading, s_bits: int = 6) -> float:
    """``b.time_s − a.time_s`` (s), wrapped into ±half the clock's period (2**s_bits s)."""
    period = float(1 << s_bits)
    d = (b.time_s - a.time_s + period / 2) % period - period / 2
    return float(d)
