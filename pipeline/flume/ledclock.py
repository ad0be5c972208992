"""An LED binary clock in the virtual flume (thesis §2.2.2): a row of LEDs showing board time.

Bits ``0 .. ms_bits−1`` show the milliseconds within the second (0..999), the next ``s_bits`` the
whole seconds modulo ``2**s_bits`` (the firmware's ``led_mask``).  The LEDs sit on a bar at world
``origin_mm`` spaced ``pitch_mm`` along ``direction`` (world mm); LED ``i`` is bit ``i``.

During an exposure the LEDs keep counting: each LED's brightness in the image is the fraction of the
exposure it was lit (:func:`lit_fractions`), which is what a real sensor integrates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.stereo.camera import Camera
from tankside.pipeline.types import Array


def led_mask(t_s: float, ms_bits: int = 10, s_bits: int = 6) -> int:
    """The LED pattern at board time ``t_s`` (s), as the firmware shows it."""
    us = int(np.floor(t_s * 1e6 + 1e-6))
    ms, s = (us // 1000) % 1000, us // 1_000_000
    return (ms & ((1 << ms_bits) - 1)) | ((s & ((1 << s_bits) - 1)) << ms_bits)


def lit_fractions(t0_s: float, exposure_s: float, ms_bits: int = 10, s_bits: int = 6) -> Array:
    """Fraction (0..1) of the exposure ``[t0_s, t0_s + exposure_s)`` each of the ``ms_bits + s_bits`` LEDs was lit."""
    n = ms_bits + s_bits
    if exposure_s <= 0:
        mask = led_mask(t0_s, ms_bits, s_bits)
        return np.array([(mask >> i) & 1 for i in range(n)], dtype=np.float64)
    # LED states change only on millisecond boundaries: split the exposure there.
    edges = np.arange(np.floor(t0_s * 1e3) + 1, np.ceil((t0_s + exposure_s) * 1e3)) / 1e3
    bounds = np.concatenate([[t0_s], edges, [t0_s + exposure_s]])
    weights = np.diff(bounds) / exposure_s
    mids = (bounds[:-1] + bounds[1:]) / 2
    masks = np.array([led_mask(float(m), ms_bits, s_bits) for m in mids], dtype=np.int64)
    bits = (masks[:, None] >> np.arange(n)[None, :]) & 1
    return np.asarray(weights @ bits, dtype=np.float64)


@dataclass(frozen=True)
class LedClock:
    """The LED bar: where it is (world mm) and how it counts."""

    origin_mm: tuple[float, float, float] = (-64.0, -215.0, 0.0)
    pitch_mm: float = 8.0
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    ms_bits: int = 10
    s_bits: int = 6
    led_mm: float = 1.2  # LED emitter standard deviation, mm
    peak_dn: float = 220.0  # a fully lit LED's peak level at the reference exposure

    @property
    def n_leds(self) -> int:
        return self.ms_bits + self.s_bits

    def world_points(self) -> Array:
        """(n_leds, 3) world mm of the LED centres, bit 0 first."""
        d = np.asarray(self.direction, dtype=np.float64)
        d /= np.linalg.norm(d)
        return np.asarray(self.origin_mm, dtype=np.float64) + np.arange(self.n_leds)[:, None] * self.pitch_mm * d

    def centres_px(self, cam: Camera, scale: float = 1.0) -> Array:
        """(n_leds, 2) pixel centres in ``cam`` (× ``scale`` for a binned sensor)."""
        return np.asarray(cam.project(self.world_points()), dtype=np.float64) * scale

    def draw(self, img: NDArray[np.float32], centres: Array, fractions: Array, sigma_px: float) -> None:
        """Add the LEDs (Gaussian spots, peak ``peak_dn × fraction``) to ``img`` (H, W) in place."""
        h, w = img.shape
        r = int(np.ceil(3 * sigma_px)) + 1
        for (u, v), f in zip(centres, fractions, strict=True):
            if f <= 0 or not (np.isfinite(u) and np.isfinite(v)):
                continue
            x0, x1 = max(int(u) - r, 0), min(int(u) + r + 2, w)
            y0, y1 = max(int(v) - r, 0), min(int(v) + r + 2, h)
            if x0 >= x1 or y0 >= y1:
                continue
            yy, xx = np.mgrid[y0:y1, x0:x1]
            g = np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * sigma_px**2))
            img[y0:y1, x0:x1] += np.float32(self.peak_dn * f) * g.astype(np.float32)
