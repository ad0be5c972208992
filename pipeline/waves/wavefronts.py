"""Wavefronts: crest arrival time per node, local celerity along rows, linear-theory comparison.

The crest arrival (thesis Fig. 3.4c, red dots) is the time of the first crest of the incident train
at a node: the maximum of the first excursion of η above ``threshold`` × the node's peak |η|,
located by a least-squares parabola through the samples above 85 % of that crest (robust
to noise on a flat crest).  Local celerity along a row is
dX/dt_arrival from a least-squares line over ``span`` neighbouring columns (mm/s); from a phase map
it is ω / (∂φ/∂X).
"""

from __future__ import annotations

import numpy as np
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.waves.dispersion import phase_celerity, shallow_celerity
from tankside.pipeline.waves.harmonic import unwrap_phase


def crest_arrival(eta: np.ndarray, t_s: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """First-crest arrival time (R,C) s of ``eta`` (T,R,C) mm; NaN where no crest was found."""
    if not 0 < threshold < 1:
        raise AnalysisError(f"threshold {threshold} must lie in (0, 1) of the node's peak elevation")
    e = np.where(np.isfinite(eta), eta, 0.0)
    n_t = e.shape[0]
    peak = np.max(np.abs(e), axis=0)
    above = e > threshold * peak[None]
    first = np.where(above.any(axis=0), np.argmax(above, axis=0), n_t)
    out = np.full(e.shape[1:], np.nan)
    for idx in np.ndindex(e.shape[1:]):
        i = int(first[idx])
        if i >= n_t - 1 or peak[idx] <= 0:
            continue
        v = e[(slice(None), *idx)]
        level = threshold * peak[idx]
        k = i
        while k + 1 < n_t and v[k + 1] > level:
            k += 1
        seg = slice(i, k + 1)  # the first above-threshold excursion: the first crest
        top = v[seg].max()
        sel = np.nonzero(v[seg] >= 0.85 * top)[0] + i
        if sel.size < 3:
            j = int(sel[0]) if sel.size else i
            out[idx] = t_s[j]
            continue
        tt = t_s[sel] - t_s[sel].mean()
        a2, a1, _ = np.polyfit(tt, v[sel], 2)
        tc = -a1 / (2 * a2) if a2 < 0 else 0.0
        out[idx] = t_s[sel].mean() + float(np.clip(tc, tt.min(), tt.max()))
    return out


def _row_slope(x: np.ndarray, v: np.ndarray, span: int) -> np.ndarray:
    """d v / d x along each row by local least squares over ``span`` columns (R,C)."""
    r, c = x.shape
    out = np.full((r, c), np.nan)
    h = span // 2
    for i in range(r):
        for j in range(c):
            sl = slice(max(0, j - h), min(c, j + h + 1))
            xx, vv = x[i, sl], v[i, sl]
            ok = np.isfinite(xx) & np.isfinite(vv)
            if ok.sum() >= 3 and np.ptp(xx[ok]) > 0:
                out[i, j] = np.polyfit(xx[ok], vv[ok], 1)[0]
    return out


def celerity_from_arrival(x0: np.ndarray, arrival_s: np.ndarray, span: int = 5) -> np.ndarray:
    """Local celerity (R,C) mm/s = 1 / (d t_arrival / dX) along rows."""
    if span < 3:
        raise AnalysisError(f"span {span} columns must be >= 3")
    slope = _row_slope(x0, arrival_s, span)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(slope > 0, 1.0 / slope, np.nan)


def celerity_from_phase(x0: np.ndarray, phase: np.ndarray, freq_hz: float, span: int = 5) -> np.ndarray:
    """Local phase celerity (R,C) mm/s = ω / (∂φ/∂X) from a harmonic-fit phase map (rad)."""
    if span < 3:
        raise AnalysisError(f"span {span} columns must be >= 3")
    slope = _row_slope(x0, unwrap_phase(phase), span)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(slope > 0, 2 * np.pi * freq_hz / slope, np.nan)


def linear_celerity(depth_mm: np.ndarray | float, freq_hz: float) -> dict[str, np.ndarray]:
    """Linear-theory celerity for the local depth: ``{"shallow": √(gh), "dispersion": ω/k}`` mm/s."""
    return {"shallow": shallow_celerity(depth_mm), "dispersion": phase_celerity(freq_hz, depth_mm)}
