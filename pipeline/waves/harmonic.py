"""Least-squares harmonic fit of regular waves, per node, over a time window.

Model per node: ``η(t) = a cos(ω t − φ) + c0 + c1 (t − t̄)`` with ω = 2π f; so φ (rad) grows with
distance along the propagation direction (φ = k x for ``a cos(ω t − k x)``).  Unmeasured (NaN)
samples are left out node by node.  ``fit_residual`` is the RMS of η minus the model (mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tankside.pipeline.errors import AnalysisError


@dataclass
class HarmonicFit:
    """Per-node fit results, each (R,C): amplitude mm, phase rad in (−π, π], residual mm, samples used."""

    amplitude: np.ndarray
    phase: np.ndarray
    fit_residual: np.ndarray
    n_samples: np.ndarray
    window: tuple[float, float]
    freq_hz: float


def check_window(t_s: np.ndarray, window: tuple[float, float] | None, freq_hz: float) -> tuple[float, float]:
    """Validate frequency and window against the record; returns the (t0, t1) used (s)."""
    t = np.asarray(t_s, dtype=float)
    if t.size < 2:
        raise AnalysisError(f"record of {t.size} frames is too short")
    fs = 1.0 / float(np.median(np.diff(t)))
    if not (freq_hz > 0 and np.isfinite(freq_hz)):
        raise AnalysisError(f"frequency {freq_hz} Hz must be > 0 Hz")
    if freq_hz >= fs / 2.0:
        raise AnalysisError(f"frequency {freq_hz:g} Hz is at or above the Nyquist frequency {fs / 2.0:g} Hz")
    t0, t1 = (float(t[0]), float(t[-1])) if window is None else (float(window[0]), float(window[1]))
    eps = 1.0 / fs  # the last sample covers one frame interval
    if not t0 < t1:
        raise AnalysisError(f"window {t0:g}:{t1:g} s is empty (start must precede end)")
    if t0 < t[0] - eps or t1 > t[-1] + eps:
        raise AnalysisError(f"window {t0:g}:{t1:g} s lies outside the record {t[0]:g}:{t[-1]:g} s")
    if t1 - t0 < 1.0 / freq_hz - eps:
        raise AnalysisError(
            f"window {t0:g}:{t1:g} s ({t1 - t0:.3g} s) is shorter than one period {1.0 / freq_hz:.3g} s"
        )
    return t0, t1


def harmonic_fit(
    eta: np.ndarray, t_s: np.ndarray, freq_hz: float, window: tuple[float, float] | None = None
) -> HarmonicFit:
    """Fit amplitude and phase at ``freq_hz`` for every node of ``eta`` (T,R,C) over ``window`` (s)."""
    t = np.asarray(t_s, dtype=float)
    if eta.ndim != 3 or eta.shape[0] != t.size:
        raise AnalysisError(f"eta shape {eta.shape} does not match {t.size} times as (time, row, col)")
    t0, t1 = check_window(t, window, freq_hz)
    sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    tw = t[sel]
    e = eta[sel].reshape(tw.size, -1)
    w = np.isfinite(e)
    e0 = np.where(w, e, 0.0)
    om = 2.0 * np.pi * freq_hz
    design = np.column_stack([np.cos(om * tw), np.sin(om * tw), np.ones_like(tw), tw - tw.mean()])
    wf = w.astype(float)
    normal = np.einsum("tn,tp,tq->npq", wf, design, design, optimize=True)
    rhs = design.T @ e0  # (p, N)
    n_used = w.sum(axis=0)
    ok = n_used >= 8
    normal[~ok] = np.eye(4)
    try:
        coef = np.linalg.solve(normal, rhs.T[..., None])[..., 0]  # (N, p)
    except np.linalg.LinAlgError as exc:  # pragma: no cover - eye() fallback keeps matrices regular
        raise AnalysisError(f"harmonic fit is singular: {exc}") from exc
    resid = e0 - (design @ coef.T) * wf
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(np.sum(resid**2, axis=0) / np.maximum(n_used, 1))
    amp = np.hypot(coef[:, 0], coef[:, 1])
    phase = np.arctan2(coef[:, 1], coef[:, 0])
    shape = eta.shape[1:]
    nan = np.where(ok, 1.0, np.nan)
    return HarmonicFit(
        amplitude=(amp * nan).reshape(shape),
        phase=(phase * nan).reshape(shape),
        fit_residual=(rms * nan).reshape(shape),
        n_samples=n_used.reshape(shape),
        window=(t0, t1),
        freq_hz=float(freq_hz),
    )


def unwrap_phase(phase: np.ndarray, axis: int = 1) -> np.ndarray:
    """Unwrap a (R,C) phase map along ``axis`` (default columns, i.e. along X), then align rows.

    NaNs are skipped within a row; rows are offset by multiples of 2π to agree with the row above.
    """
    p = np.array(phase, dtype=float)
    if axis == 0:
        return unwrap_phase(p.T, axis=1).T
    for r in range(p.shape[0]):
        ok = np.isfinite(p[r])
        if ok.any():
            p[r, ok] = np.unwrap(p[r, ok])
    for r in range(1, p.shape[0]):
        both = np.isfinite(p[r]) & np.isfinite(p[r - 1])
        if both.any():
            d = np.nanmedian(p[r - 1, both] - p[r, both])
            p[r] += 2.0 * np.pi * np.round(d / (2.0 * np.pi))
    return p
