"""Wave spectra: JONSWAP generator, random-phase synthesis and spectral parameters.

Units: frequency in Hz, elevation in mm, spectral density in mm^2/Hz, time in s.
Spectral moments are integrated with the trapezoidal rule over the frequency array as given, so
``4 * sqrt(m0)`` of a :func:`jonswap_spectrum` output equals the requested ``hm0_mm`` to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal
from tankside.pipeline.errors import SpectrumError

_G_MM_S2 = 9806.65  # standard gravity, mm/s^2


def trapezoid_weights(f_hz: np.ndarray) -> np.ndarray:
    """Bin widths (Hz) such that ``sum(S * w)`` is the trapezoidal integral of ``S`` over ``f_hz``."""
    f = np.asarray(f_hz, dtype=float)
    w = np.zeros_like(f)
    if f.size >= 2:
        d = np.diff(f)
        w[:-1] += d / 2.0
        w[1:] += d / 2.0
    return w


def spectral_moment(f_hz: np.ndarray, s: np.ndarray, n: int) -> float:
    """n-th spectral moment ``m_n = ∫ f^n S(f) df`` (trapezoid; bins at f = 0 skipped for n < 0)."""
    f = np.asarray(f_hz, dtype=float)
    s = np.asarray(s, dtype=float)
    w = trapezoid_weights(f)
    if n < 0:
        keep = f > 0
        return float(np.sum(f[keep] ** n * s[keep] * w[keep]))
    return float(np.sum(f**n * s * w))


def _check_freqs(f: np.ndarray) -> None:
    if f.ndim != 1 or f.size < 2:
        raise SpectrumError(f"frequency array must be 1-D with >= 2 values, got shape {f.shape}")
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise SpectrumError("frequencies must be finite and >= 0 Hz")
    if np.any(np.diff(f) <= 0):
        raise SpectrumError("frequencies must be strictly increasing (Hz)")


def jonswap_spectrum(
    f_hz: np.ndarray,
    hm0_mm: float,
    tp_s: float,
    gamma: float = 3.3,
    sigma_a: float = 0.07,
    sigma_b: float = 0.09,
) -> np.ndarray:
    """JONSWAP variance density ``S(f)`` in mm^2/Hz on ``f_hz`` (shape (F,)).

    Shape: ``f^-5 exp(-5/4 (fp/f)^4) gamma^r`` with ``r = exp(-(f-fp)^2 / (2 sigma^2 fp^2))``,
    ``sigma = sigma_a`` for ``f <= fp`` and ``sigma_b`` above; the level is then scaled so that
    ``4 sqrt(m0) == hm0_mm`` exactly over the given array (trapezoid rule).
    """
    f = np.asarray(f_hz, dtype=float)
    _check_freqs(f)
    if not (hm0_mm >= 0 and np.isfinite(hm0_mm)):
        raise SpectrumError(f"hm0 {hm0_mm} mm must be finite and >= 0 mm")
    if not (tp_s > 0 and np.isfinite(tp_s)):
        raise SpectrumError(f"tp {tp_s} s must be finite and > 0 s")
    if gamma < 1:
        raise SpectrumError(f"gamma {gamma} must be >= 1")
    if sigma_a <= 0 or sigma_b <= 0:
        raise SpectrumError(f"sigma_a {sigma_a}, sigma_b {sigma_b} must be > 0")
    fp = 1.0 / tp_s
    shape = np.zeros_like(f)
    pos = f > 0
    fk = f[pos]
    sigma = np.where(fk <= fp, sigma_a, sigma_b)
    r = np.exp(-((fk - fp) ** 2) / (2.0 * sigma**2 * fp**2))
    shape[pos] = _G_MM_S2**2 * (2 * np.pi) ** -4 * fk**-5 * np.exp(-1.25 * (fp / fk) ** 4) * gamma**r
    m0 = spectral_moment(f, shape, 0)
    if m0 <= 0:
        raise SpectrumError(f"frequency range {f[0]}..{f[-1]} Hz holds no energy for tp {tp_s} s")
    return shape * (hm0_mm / 4.0) ** 2 / m0


def random_phase_series(
    f_hz: np.ndarray, S: np.ndarray, duration_s: float, fs_hz: float, seed: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """Random-phase synthesis ``eta(t) = Σ a_i cos(2π f_i t + φ_i)``, ``a_i = sqrt(2 S_i Δf_i)``.

    ``Δf_i`` are the trapezoid weights of ``f_hz``, so the series variance over a whole number of
    periods equals ``m0`` of the spectrum.  Returns ``t_s`` (N,) starting at 0 and ``eta_mm`` (N,),
    ``N = round(duration_s * fs_hz)``; phases uniform on [0, 2π) from ``numpy.random.default_rng(seed)``.
    """
    f = np.asarray(f_hz, dtype=float)
    s = np.asarray(S, dtype=float)
    _check_freqs(f)
    if s.shape != f.shape:
        raise SpectrumError(f"spectrum shape {s.shape} does not match frequency shape {f.shape}")
    if np.any(~np.isfinite(s)) or np.any(s < 0):
        raise SpectrumError("spectral density must be finite and >= 0 mm^2/Hz")
    if not (duration_s > 0 and fs_hz > 0):
        raise SpectrumError(f"duration {duration_s} s and sample rate {fs_hz} Hz must be > 0")
    active = s > 0
    if np.any(f[active] > fs_hz / 2.0):
        raise SpectrumError(f"frequency {f[active].max():.4g} Hz with energy exceeds Nyquist {fs_hz / 2.0:.4g} Hz")
    n = round(duration_s * fs_hz)
    t = np.arange(n) / fs_hz
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=f.size)
    amp = np.sqrt(2.0 * s * trapezoid_weights(f))
    fa, aa, pa = f[active], amp[active], phase[active]
    eta = np.empty(n)
    step = max(1, 2_000_000 // max(1, fa.size))
    for i in range(0, n, step):
        tt = t[i : i + step, None]
        eta[i : i + step] = np.cos(2.0 * np.pi * fa[None, :] * tt + pa[None, :]) @ aa
    return t, eta


@dataclass(frozen=True)
class SpectralParameters:
    """Integral parameters of a variance spectrum (mm, s)."""

    hm0_mm: float
    tp_s: float
    te_s: float
    tm02_s: float


def spectral_parameters(f_hz: np.ndarray, S: np.ndarray) -> SpectralParameters:
    """Hm0 = 4 sqrt(m0), Tp = 1/f at max S, Te = m_-1/m0, Tm02 = sqrt(m0/m2) of ``S`` on ``f_hz``."""
    f = np.asarray(f_hz, dtype=float)
    s = np.asarray(S, dtype=float)
    if s.shape != f.shape:
        raise SpectrumError(f"spectrum shape {s.shape} does not match frequency shape {f.shape}")
    m0 = spectral_moment(f, s, 0)
    if not m0 > 0:
        raise SpectrumError("spectrum holds no energy (m0 = 0 mm^2)")
    m_1 = spectral_moment(f, s, -1)
    m2 = spectral_moment(f, s, 2)
    ip = int(np.argmax(np.where(f > 0, s, -np.inf)))
    return SpectralParameters(
        hm0_mm=4.0 * float(np.sqrt(m0)),
        tp_s=1.0 / float(f[ip]),
        te_s=m_1 / m0,
        tm02_s=float(np.sqrt(m0 / m2)),
    )


def welch_spectrum(
    eta_mm: np.ndarray, fs_hz: float, segment_s: float | None = None, detrend: str = "constant"
) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch density of ``eta_mm`` along its last axis: ``(f_hz (F,), S (..., F) mm^2/Hz)``.

    Hann window, 50 % overlap; ``segment_s`` defaults to half the record (three half-overlapping
    segments, >= 8 samples).
    NaNs are not allowed (fill or drop nodes first).
    """
    x = np.asarray(eta_mm, dtype=float)
    if x.shape[-1] < 8:
        raise SpectrumError(f"record of {x.shape[-1]} samples is too short for a spectrum (need >= 8)")
    if not np.all(np.isfinite(x)):
        raise SpectrumError("elevation record holds NaN; fill or drop unmeasured nodes first")
    n = x.shape[-1]
    nper = n // 2 if segment_s is None else round(segment_s * fs_hz)
    if nper < 8 or nper > n:
        raise SpectrumError(f"segment of {nper} samples must lie within 8..{n} samples")
    f, s = signal.welch(x, fs=fs_hz, window="hann", nperseg=nper, detrend=detrend, axis=-1)
    return f, s


STANDARD_GRAVITY_M_S2 = 9.80665


def check_gravity(g_m_s2: float) -> float:
    """``g`` in m/s², checked finite and within 9.7..9.9 m/s² (Earth's surface: 9.78 at the equator, 9.83 at the
    poles); errors name the value and the range."""
    g = float(g_m_s2)
    if not (np.isfinite(g) and 9.7 <= g <= 9.9):
        raise SpectrumError(f"g {g_m_s2} m/s² is outside 9.7..9.9 m/s² (Earth's surface; standard 9.80665)")
    return g


def gravity_products(
    f_hz: np.ndarray,
    S: np.ndarray,
    tp_s: float,
    g_m_s2: float = STANDARD_GRAVITY_M_S2,
    depth_mm: float | None = None,
    rho_kg_m3: float = 1025.0,
) -> dict[str, float | str]:
    """What gravity enters, for a variance spectrum S (mm²/Hz) on f (Hz): the wavelength at Tp (mm, linear
    dispersion at ``depth_mm``, deep water when None) and the energy flux J = ρ g Σ S(f) c_g(f) Δf (W/m, as
    MHKiT's ``energy_flux``; deep water c_g = g / (4π f)).  ``g_m_s2`` is stated back."""
    from tankside.pipeline.waves.dispersion import group_celerity, wavenumber

    g = check_gravity(g_m_s2)
    if not (np.isfinite(rho_kg_m3) and 900 <= rho_kg_m3 <= 1100):
        raise SpectrumError(f"water density {rho_kg_m3} kg/m³ is outside 900..1100 kg/m³")
    f = np.asarray(f_hz, dtype=float)
    s_m2 = np.asarray(S, dtype=float) * 1e-6  # mm²/Hz → m²/Hz
    pos = f > 0
    if depth_mm is None:
        wavelength_mm = g * tp_s**2 / (2 * np.pi) * 1000.0
        cg = np.zeros_like(f)
        cg[pos] = g / (4 * np.pi * f[pos])
        water = "deep"
    else:
        if not (np.isfinite(depth_mm) and depth_mm > 0):
            raise SpectrumError(f"depth {depth_mm} mm must be finite and > 0 mm")
        g_mm = g * 1000.0
        wavelength_mm = float(2 * np.pi / wavenumber(1.0 / tp_s, depth_mm, g_mm))
        cg = np.zeros_like(f)
        cg[pos] = group_celerity(f[pos], depth_mm, g_mm) / 1000.0
        water = f"depth {depth_mm:g} mm"
    flux = float(rho_kg_m3 * g * np.sum(s_m2 * cg * trapezoid_weights(f)))
    return {
        "g_m_s2": g,
        "wavelength_tp_mm": float(wavelength_mm),
        "energy_flux_w_per_m": flux,
        "rho_kg_m3": float(rho_kg_m3),
        "water": water,
    }


def series_spectrum(
    t_s: np.ndarray,
    eta_mm: np.ndarray,
    segment_s: float | None = None,
    g_m_s2: float = STANDARD_GRAVITY_M_S2,
    depth_mm: float | None = None,
    rho_kg_m3: float = 1025.0,
    min_periods_per_segment: float = 2.0,
) -> dict[str, object]:
    """Welch spectrum and parameters of a plain, uniformly sampled elevation record (a probe or a buoy): no
    still-water frames needed (the record's mean is taken off each segment).

    Checks: ≥ 8 finite samples, strictly increasing time, steps within 1 % of the median (else the sample is
    named), and Welch segments at least ``min_periods_per_segment`` peak periods long (the spectral peak must be
    resolved).  Returns hm0_mm, tp_s, te_s, tm02_s, fs_hz, segment_s, n_segments, duration_s, the spectrum, and
    :func:`gravity_products` (g stated)."""
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(eta_mm, dtype=float)
    if t.shape != x.shape or t.ndim != 1 or t.size < 8:
        raise SpectrumError(f"a series needs ≥ 8 samples of time and value (got {t.size} and {x.size})")
    bad = np.flatnonzero(~(np.isfinite(t) & np.isfinite(x)))
    if bad.size:
        raise SpectrumError(
            f"sample {int(bad[0])} (t {t[bad[0]]:g} s) is not a number: a spectrum needs a gap-free "
            f"record ({bad.size} such samples)"
        )
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise SpectrumError(f"time must increase: sample {k + 1} at {t[k + 1]:g} s follows {t[k]:g} s")
    step = float(np.median(dt))
    off = np.abs(dt / step - 1)
    if np.any(off > 0.01):
        k = int(np.argmax(off))
        raise SpectrumError(
            f"the series is not uniformly sampled: step {dt[k]:.6g} s before sample {k + 1} "
            f"(t {t[k + 1]:g} s) vs the median {step:.6g} s (limit ±1 %); resample it first"
        )
    fs = 1.0 / step
    f, s = welch_spectrum(x, fs, segment_s)
    p = spectral_parameters(f, s)
    seg = (x.size // 2 if segment_s is None else round(segment_s * fs)) / fs
    if seg < min_periods_per_segment * p.tp_s:
        raise SpectrumError(
            f"Welch segments of {seg:.4g} s hold {seg / p.tp_s:.2g} peak periods (Tp {p.tp_s:.4g} s); "
            f"need ≥ {min_periods_per_segment:g}: a longer record or a longer --segment"
        )
    n_seg = int((x.size - round(seg * fs)) // (round(seg * fs) // 2) + 1)
    out: dict[str, object] = {
        "hm0_mm": p.hm0_mm,
        "tp_s": p.tp_s,
        "te_s": p.te_s,
        "tm02_s": p.tm02_s,
        "fs_hz": fs,
        "duration_s": float(t[-1] - t[0] + step),
        "segment_s": seg,
        "n_segments": n_seg,
        "n_samples": int(x.size),
    }
    out.update(gravity_products(f, s, p.tp_s, g_m_s2, depth_mm, rho_kg_m3))
    out.update({"frequency_hz": f.tolist(), "density_mm2_hz": s.tolist()})
    return out
