"""Linear water-wave dispersion: wavenumber, phase and group celerity for a depth.

Units: frequency Hz, depth mm, wavenumber rad/mm, celerity mm/s.  ω² = g k tanh(k h).
"""

from __future__ import annotations

import numpy as np
from tankside.pipeline.errors import AnalysisError

G_MM_S2 = 9806.65  # standard gravity, mm/s^2


def _check(freq_hz: float | np.ndarray, depth_mm: float | np.ndarray) -> None:
    if np.any(np.asarray(freq_hz) <= 0) or not np.all(np.isfinite(freq_hz)):
        raise AnalysisError(f"frequency {freq_hz} Hz must be finite and > 0 Hz")
    if np.any(np.asarray(depth_mm) <= 0) or not np.all(np.isfinite(depth_mm)):
        raise AnalysisError(f"depth {depth_mm} mm must be finite and > 0 mm")


def wavenumber(freq_hz: float | np.ndarray, depth_mm: float | np.ndarray, g_mm_s2: float = G_MM_S2) -> np.ndarray:
    """k (rad/mm) solving ω² = g k tanh(k h) by Newton iteration (broadcasts; relative error < 1e-12);
    ``g_mm_s2`` gravity (default standard gravity 9806.65 mm/s²)."""
    _check(freq_hz, depth_mm)
    g = float(g_mm_s2)
    w2 = (2.0 * np.pi * np.asarray(freq_hz, dtype=float)) ** 2
    h = np.asarray(depth_mm, dtype=float)
    k0 = w2 / g
    # Eckart's explicit approximation as the starting value
    k = k0 / np.sqrt(np.tanh(k0 * h))
    for _ in range(50):
        th = np.tanh(k * h)
        fk = g * k * th - w2
        dfk = g * (th + k * h * (1.0 - th**2))
        step = fk / dfk
        k = k - step
        if np.all(np.abs(step) <= 1e-14 * np.abs(k)):
            break
    return np.asarray(k)


def phase_celerity(freq_hz: float | np.ndarray, depth_mm: float | np.ndarray, g_mm_s2: float = G_MM_S2) -> np.ndarray:
    """Phase celerity c = ω / k (mm/s) from full linear dispersion."""
    return np.asarray(2.0 * np.pi * np.asarray(freq_hz, dtype=float) / wavenumber(freq_hz, depth_mm, g_mm_s2))


def group_celerity(freq_hz: float | np.ndarray, depth_mm: float | np.ndarray, g_mm_s2: float = G_MM_S2) -> np.ndarray:
    """Group celerity c_g = c/2 (1 + 2kh / sinh 2kh) (mm/s)."""
    k = wavenumber(freq_hz, depth_mm, g_mm_s2)
    kh2 = 2.0 * k * np.asarray(depth_mm, dtype=float)
    n = 0.5 * (1.0 + np.where(kh2 > 700, 0.0, kh2 / np.sinh(np.minimum(kh2, 700))))
    return np.asarray(n * phase_celerity(freq_hz, depth_mm, g_mm_s2))


def shallow_celerity(depth_mm: float | np.ndarray) -> np.ndarray:
    """Shallow-water celerity √(g h) (mm/s)."""
    _check(1.0, depth_mm)
    return np.asarray(np.sqrt(G_MM_S2 * np.asarray(depth_mm, dtype=float)))
