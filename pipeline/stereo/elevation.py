"""Surface elevation η from reconstructed points, at each node's mean horizontal position.

Inputs are world-frame points ``x, y, z`` of shape ``(time, row, col)`` in mm, NaN where a dot was
not measured.  The still-water reference is the least-squares plane ``z = a x + b y + c`` through the
node mean positions of the first ``still_frames`` frames (tilt included); η is the signed distance
above that plane along its normal (mm).  Because a dot lands where the projector ray meets the moving
surface, the point's horizontal position drifts with η; η is moved back to the node's mean position
``(x0, y0)`` by a first-order correction ``η(x0) ≈ η(x) − ∇η · (x − x0)`` with ∇η from neighbouring
nodes.  De-trending defaults to removing each node's own still-frame mean (a static per-node bias),
which leaves a transient wave record unbiased; "linear" removes a per-node line over the record.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from tankside.pipeline.errors import AnalysisError


@dataclass
class Elevation:
    """η and its reference. ``eta`` (T,R,C) mm; ``x0, y0`` (R,C) mm; ``measured`` (T,R,C) bool."""

    eta: np.ndarray
    x0: np.ndarray
    y0: np.ndarray
    measured: np.ndarray
    plane: tuple[float, float, float]
    still_frames: int
    still_rms_mm: float
    attrs: dict[str, str | float | int] = field(default_factory=dict)


def node_mean_positions(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean horizontal node positions over time, ``(x0, y0)`` each (R,C) mm, NaN where never measured."""
    with np.errstate(invalid="ignore"):
        cnt = np.sum(np.isfinite(x), axis=0)
        x0 = np.where(cnt > 0, np.nansum(x, axis=0) / np.maximum(cnt, 1), np.nan)
        y0 = np.where(cnt > 0, np.nansum(y, axis=0) / np.maximum(cnt, 1), np.nan)
    return x0, y0


def fit_still_plane(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, still_frames: int
) -> tuple[tuple[float, float, float], float]:
    """Fit ``z = a x + b y + c`` to the first ``still_frames`` frames; returns ``((a, b, c), rms_mm)``.

    ``rms_mm`` is the RMS temporal fluctuation of z about each node's still mean (a stillness figure).
    """
    n_t = z.shape[0]
    if still_frames < 1 or still_frames > n_t:
        raise AnalysisError(f"still frames {still_frames} outside the record of {n_t} frames (need 1..{n_t})")
    xs, ys, zs = x[:still_frames], y[:still_frames], z[:still_frames]
    xm, ym = node_mean_positions(xs, ys)
    zm, _ = node_mean_positions(zs, zs)
    ok = np.isfinite(xm) & np.isfinite(ym) & np.isfinite(zm)
    if ok.sum() < 3:
        raise AnalysisError(
            f"no still frames: only {int(ok.sum())} nodes measured in the first {still_frames} frames (need >= 3)"
        )
    a_mat = np.column_stack([xm[ok], ym[ok], np.ones(ok.sum())])
    coef, *_ = np.linalg.lstsq(a_mat, zm[ok], rcond=None)
    dev = zs - zm[None]
    rms = float(np.sqrt(np.nanmean(dev**2))) if np.any(np.isfinite(dev)) else 0.0
    return (float(coef[0]), float(coef[1]), float(coef[2])), rms


def _grid_gradient(f: np.ndarray, x0: np.ndarray, y0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """∂f/∂x, ∂f/∂y (per mm) of ``f`` (T,R,C) on the node grid positions ``x0, y0`` (R,C)."""
    xr, xc = np.gradient(x0, axis=(0, 1)) if min(x0.shape) > 1 else (np.ones_like(x0), np.ones_like(x0))
    yr, yc = np.gradient(y0, axis=(0, 1)) if min(y0.shape) > 1 else (np.ones_like(y0), np.ones_like(y0))
    fr, fc = np.gradient(f, axis=(1, 2))
    det = xr * yc - xc * yr
    with np.errstate(invalid="ignore", divide="ignore"):
        fx = (fr * yc - fc * yr) / det
        fy = (fc * xr - fr * xc) / det
    return np.nan_to_num(fx), np.nan_to_num(fy)


def _detrend(eta: np.ndarray, t: np.ndarray, mode: str, still_frames: int) -> np.ndarray:
    """Remove per node: the still-frame mean ("still"), the record mean ("mean") or the least-squares
    line over the record ("linear"), using finite samples only; "none" leaves η as it is."""
    if mode == "none":
        return eta
    if mode == "still":
        return eta - _detrend_offset(eta[:still_frames])[None]
    w = np.isfinite(eta)
    e0 = np.where(w, eta, 0.0)
    n = w.sum(axis=0)
    if mode == "mean":
        return eta - np.where(n > 0, e0.sum(axis=0) / np.maximum(n, 1), 0.0)[None]
    if mode != "linear":
        raise AnalysisError(f"detrend mode {mode!r} unknown (still, none, mean, linear)")
    tt = (t - t.mean())[:, None, None]
    st = np.sum(w * tt, axis=0)
    stt = np.sum(w * tt**2, axis=0)
    se = e0.sum(axis=0)
    ste = np.sum(e0 * tt, axis=0)
    det = n * stt - st**2
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.where(det > 0, (n * ste - st * se) / det, 0.0)
        icpt = np.where(n > 0, (se - slope * st) / np.maximum(n, 1), 0.0)
    return eta - (icpt[None] + slope[None] * tt)


def _detrend_offset(e: np.ndarray) -> np.ndarray:
    w = np.isfinite(e)
    n = w.sum(axis=0)
    return np.where(n > 0, np.where(w, e, 0.0).sum(axis=0) / np.maximum(n, 1), 0.0)


def gaussian_smooth(eta: np.ndarray, sigma_t_frames: float, sigma_xy_nodes: float) -> np.ndarray:
    """NaN-aware Gaussian smoothing of (T,R,C): normalised convolution; NaNs stay NaN."""
    if sigma_t_frames <= 0 and sigma_xy_nodes <= 0:
        return eta
    sig = (max(sigma_t_frames, 0.0), max(sigma_xy_nodes, 0.0), max(sigma_xy_nodes, 0.0))
    w = np.isfinite(eta).astype(float)
    num = ndimage.gaussian_filter(np.where(w > 0, eta, 0.0), sig, mode="nearest", truncate=3.0)
    den = ndimage.gaussian_filter(w, sig, mode="nearest", truncate=3.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    return np.where(w > 0, out, np.nan)


def compute_elevation(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    t_s: np.ndarray,
    still_frames: int = 50,
    still_tolerance_mm: float = 0.5,
    detrend: str = "still",
    sigma_t_frames: float = 0.0,
    sigma_xy_nodes: float = 0.0,
    drift_correction: bool = True,
) -> Elevation:
    """η (T,R,C) mm from points (T,R,C) mm; see the module docstring for the reference and correction.

    Raises :class:`AnalysisError` when the first ``still_frames`` frames are not still (their RMS
    fluctuation exceeds ``still_tolerance_mm``) or hold fewer than 3 measured nodes.
    """
    if not (x.shape == y.shape == z.shape) or z.ndim != 3:
        raise AnalysisError(f"x, y, z must share one (time, row, col) shape, got {x.shape}, {y.shape}, {z.shape}")
    if t_s.shape != (z.shape[0],):
        raise AnalysisError(f"time axis of {t_s.shape} does not match {z.shape[0]} frames")
    (a, b, c), rms = fit_still_plane(x, y, z, still_frames)
    if rms > still_tolerance_mm:
        raise AnalysisError(
            f"no still frames: the first {still_frames} frames fluctuate by {rms:.3g} mm RMS, "
            f"above the still tolerance {still_tolerance_mm:g} mm"
        )
    norm = float(np.sqrt(1.0 + a * a + b * b))
    eta = (z - (a * x + b * y + c)) / norm
    x0, y0 = node_mean_positions(x, y)
    measured = np.isfinite(eta)
    if drift_correction and min(z.shape[1:]) > 1:
        fx, fy = _grid_gradient(eta, x0, y0)
        eta = eta - np.nan_to_num(fx * (x - x0[None])) - np.nan_to_num(fy * (y - y0[None]))
    if detrend not in ("still", "none", "mean", "linear"):
        raise AnalysisError(f"detrend mode {detrend!r} unknown (still, none, mean, linear)")
    eta = _detrend(eta, np.asarray(t_s, dtype=float), detrend, still_frames)
    eta = gaussian_smooth(eta, sigma_t_frames, sigma_xy_nodes)
    attrs: dict[str, str | float | int] = {
        "reference": (
            f"plane z = {a:.6g} x + {b:.6g} y + {c:.6g} mm fitted to the first {still_frames} frames; "
            "eta is the signed distance along its normal"
        ),
        "still_frames": still_frames,
        "still_rms_mm": rms,
        "detrend": detrend,
        "drift_correction": int(drift_correction),
        "smoothing": (
            f"Gaussian, sigma {sigma_t_frames:g} frames in time, {sigma_xy_nodes:g} nodes in row/col, "
            "truncated at 3 sigma, NaN-normalised"
            if (sigma_t_frames > 0 or sigma_xy_nodes > 0)
            else "none"
        ),
    }
    return Elevation(eta, x0, y0, measured, (a, b, c), still_frames, rms, attrs)


def xtz_slice(eta: np.ndarray, x0: np.ndarray, row: int) -> tuple[np.ndarray, np.ndarray]:
    """η(x, t) along grid row ``row``: ``(x_mm (C,), eta (T,C) mm)``."""
    if not 0 <= row < eta.shape[1]:
        raise AnalysisError(f"row {row} outside the grid of {eta.shape[1]} rows")
    return x0[row], eta[:, row, :]
