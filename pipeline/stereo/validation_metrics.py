"""Validation metrics of the reconstruction (thesis §2.5): still-water flatness and profile errors.

Surfaces are node grids: ``x, y, z`` (R,C) mm (one frame or a time mean), NaN where unmeasured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tankside.pipeline.errors import AnalysisError


def rms_roughness(z: np.ndarray) -> float:
    """Eq. 2.42: R_ms = sqrt(mean((z_i − z̄)²)) over finite points (mm)."""
    v = np.asarray(z, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise AnalysisError("no measured points for the roughness")
    return float(np.sqrt(np.mean((v - v.mean()) ** 2)))


def gaussian_curvature(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Eq. 2.43: K = (f_xx f_yy − f_xy²) / (1 + f_x² + f_y²)² (1/mm²) at every node (R,C).

    Derivatives by finite differences on the node grid mapped to (x, y) through the grid Jacobian.
    """
    if not (x.shape == y.shape == z.shape) or z.ndim != 2 or min(z.shape) < 3:
        raise AnalysisError(f"curvature needs matching (R,C) grids of at least 3x3, got {z.shape}")

    def grad(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xr, xc = np.gradient(x)
        yr, yc = np.gradient(y)
        fr, fc = np.gradient(f)
        det = xr * yc - xc * yr
        with np.errstate(invalid="ignore", divide="ignore"):
            return (fr * yc - fc * yr) / det, (fc * xr - fr * xc) / det

    fx, fy = grad(z)
    fxx, fxy = grad(fx)
    _, fyy = grad(fy)
    return np.asarray((fxx * fyy - fxy**2) / (1.0 + fx**2 + fy**2) ** 2)


def mean_gaussian_curvature(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> float:
    """Mean of eq. 2.43 over the nodes where it is defined (1/mm²)."""
    k = gaussian_curvature(x, y, z)
    return float(np.nanmean(k))


def relative_error(z: np.ndarray, z_ref: float, camera_distance_mm: float) -> np.ndarray:
    """(z − z_ref) / camera distance (dimensionless; × 100 for %), as in thesis Fig. 2.17."""
    if camera_distance_mm <= 0:
        raise AnalysisError(f"camera distance {camera_distance_mm} mm must be > 0 mm")
    return (np.asarray(z, dtype=float) - z_ref) / camera_distance_mm


@dataclass(frozen=True)
class ProfileDeviation:
    """Max and RMS deviation from a known profile, horizontal (XY) and vertical (Z), mm."""

    max_xy_mm: float
    rms_xy_mm: float
    max_z_mm: float
    rms_z_mm: float
    n_points: int


def profile_deviation(measured: np.ndarray, truth: np.ndarray) -> ProfileDeviation:
    """Compare measured points (..., 3) mm to the known profile's points (..., 3) mm, NaNs skipped."""
    m, t = np.asarray(measured, dtype=float), np.asarray(truth, dtype=float)
    if m.shape != t.shape or m.shape[-1] != 3:
        raise AnalysisError(f"measured {m.shape} and true {t.shape} points must match as (..., 3)")
    d = (m - t).reshape(-1, 3)
    d = d[np.all(np.isfinite(d), axis=1)]
    if d.shape[0] == 0:
        raise AnalysisError("no measured point to compare with the profile")
    dxy = np.hypot(d[:, 0], d[:, 1])
    dz = np.abs(d[:, 2])
    return ProfileDeviation(
        float(dxy.max()),
        float(np.sqrt(np.mean(dxy**2))),
        float(dz.max()),
        float(np.sqrt(np.mean(dz**2))),
        int(d.shape[0]),
    )
