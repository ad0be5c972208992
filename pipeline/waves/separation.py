"""Incident / reflected wave separation from virtual probes along the flume (linear waves).

At probe positions x_n (mm, along X) the complex Fourier amplitude of η at frequency f is modelled as
``Z_n = A_I e^{-i k x_n} + A_R e^{+i k x_n}`` (incident travels +X), k from linear dispersion.
Goda & Suzuki (1976) solve it from two probes; Zelt & Skjelbreia (1992) by least squares from N
probes.  The system is ill-conditioned where k Δx ≈ nπ; spacings are refused when
``|sin(k Δx)| < min_sin`` (two-point) or when the design matrix's condition number exceeds
``max_cond`` (N-point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.waves.dispersion import wavenumber


@dataclass(frozen=True)
class Separation:
    """Frequencies (F,) Hz, incident and reflected amplitudes (F,) mm, reflection coefficient (F,)."""

    freq_hz: np.ndarray
    incident_mm: np.ndarray
    reflected_mm: np.ndarray
    reflection_coefficient: np.ndarray


def _spectra(series: np.ndarray, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided complex amplitudes (F, N) mm of probe series (T, N)."""
    x = np.asarray(series, dtype=float)
    if x.ndim != 2 or not np.all(np.isfinite(x)):
        raise AnalysisError("probe series must be a finite (time, probe) array (fill NaNs first)")
    n = x.shape[0]
    z = np.fft.rfft(x - x.mean(axis=0), axis=0) * (2.0 / n)
    return np.fft.rfftfreq(n, 1.0 / fs_hz), z


def _solve(z: np.ndarray, x_mm: np.ndarray, k: float) -> tuple[complex, complex, float]:
    m = np.column_stack([np.exp(-1j * k * x_mm), np.exp(1j * k * x_mm)])
    sv = np.linalg.svd(m, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    sol, *_ = np.linalg.lstsq(m, z, rcond=None)
    return complex(sol[0]), complex(sol[1]), cond


def separate(
    series: np.ndarray,
    x_mm: np.ndarray,
    fs_hz: float,
    depth_mm: float,
    band_hz: tuple[float, float],
    min_sin: float = 0.2,
    max_cond: float = 5.0,
) -> Separation:
    """Separate incident and reflected amplitude per FFT bin inside ``band_hz``.

    ``series`` (T, N) mm at probes ``x_mm`` (N,); N = 2 uses Goda–Suzuki's two-point test of
    conditioning (|sin kΔx| >= ``min_sin``), N >= 3 the least-squares method with its condition
    number.  Raises :class:`AnalysisError` naming the first ill-conditioned frequency.
    """
    x = np.asarray(x_mm, dtype=float)
    if x.ndim != 1 or x.size < 2 or series.shape[1:] != x.shape:
        raise AnalysisError(f"need >= 2 probe positions matching the series, got {x.shape} and {series.shape}")
    f, z = _spectra(series, fs_hz)
    sel = (f >= band_hz[0]) & (f <= band_hz[1]) & (f > 0)
    if not sel.any():
        raise AnalysisError(f"band {band_hz[0]:g}..{band_hz[1]:g} Hz holds no frequency bin")
    inc, ref = [], []
    for fi, zi in zip(f[sel], z[sel], strict=True):
        k = float(wavenumber(fi, depth_mm))
        if x.size == 2:
            s = abs(np.sin(k * (x[1] - x[0])))
            if s < min_sin:
                raise AnalysisError(
                    f"probe spacing {x[1] - x[0]:g} mm is ill-conditioned at {fi:.3g} Hz: "
                    f"|sin(k dx)| = {s:.3f} below {min_sin:g} (spacing near a multiple of half a wavelength)"
                )
        a_i, a_r, cond = _solve(zi, x, k)
        if x.size > 2 and cond > max_cond:
            raise AnalysisError(
                f"probe array is ill-conditioned at {fi:.3g} Hz: condition number {cond:.3g} above {max_cond:g}"
            )
        inc.append(abs(a_i))
        ref.append(abs(a_r))
    ai, ar = np.array(inc), np.array(ref)
    with np.errstate(divide="ignore", invalid="ignore"):
        kr = np.where(ai > 0, ar / ai, np.nan)
    return Separation(f[sel], ai, ar, kr)
