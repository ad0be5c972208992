"""Wave-Surface RAO (thesis eq. 3.2): amplitude with a structure over amplitude without, per node.

Both runs are harmonic fits of the same waveform.  When the two grids hold the same nodes at the same
places (within ``match_tol_mm``) the ratio is taken node by node; otherwise the *without* run is
interpolated to the *with* run's mean node positions — amplitude linearly, phase through its unit
phasor e^{iφ} (so a travelling wave's phase gradient does not shrink the amplitude) — and nodes
outside the *without* run's footprint are NaN.  Grids that overlap on fewer than ``min_overlap`` of
the *with* nodes are refused.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import QhullError
from tankside.pipeline.errors import AnalysisError


def _interp(px: np.ndarray, py: np.ndarray, vals: np.ndarray, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
    pts = np.column_stack([px, py])
    try:
        f = LinearNDInterpolator(pts, vals)
    except QhullError as exc:
        raise AnalysisError(f"grids cannot be matched: the reference nodes are degenerate ({exc})") from exc
    return np.asarray(f(qx, qy))


def rao_map(
    amp_with: np.ndarray,
    phase_with: np.ndarray,
    x0_with: np.ndarray,
    y0_with: np.ndarray,
    amp_without: np.ndarray,
    phase_without: np.ndarray,
    x0_without: np.ndarray,
    y0_without: np.ndarray,
    match_tol_mm: float = 0.5,
    min_overlap: float = 0.5,
) -> dict[str, np.ndarray]:
    """RAO map on the *with* grid: dict of (R,C) arrays ``rao`` (1), ``phase_shift`` (rad, with −
    without, wrapped to (−π, π]), ``x0``, ``y0`` (mm), ``amplitude_with``, ``amplitude_without`` (mm)
    and ``interpolated`` (1 where the *without* value was interpolated)."""
    aw, pw = np.asarray(amp_with, float), np.asarray(phase_with, float)
    ao, po = np.asarray(amp_without, float), np.asarray(phase_without, float)
    xw, yw = np.asarray(x0_with, float), np.asarray(y0_with, float)
    xo, yo = np.asarray(x0_without, float), np.asarray(y0_without, float)
    if not (aw.shape == pw.shape == xw.shape == yw.shape):
        raise AnalysisError(f"with-run arrays disagree in shape: {aw.shape}, {pw.shape}, {xw.shape}, {yw.shape}")
    if not (ao.shape == po.shape == xo.shape == yo.shape):
        raise AnalysisError(f"without-run arrays disagree in shape: {ao.shape}, {po.shape}, {xo.shape}")
    same = aw.shape == ao.shape
    if same:
        d = np.hypot(xw - xo, yw - yo)
        same = bool(np.nanmax(d) <= match_tol_mm) if np.any(np.isfinite(d)) else False
    if same:
        ao_i, po_i = ao, po
        interp = np.zeros(aw.shape, dtype=np.int8)
    else:
        ok = np.isfinite(ao) & np.isfinite(po) & np.isfinite(xo) & np.isfinite(yo)
        if ok.sum() < 3:
            raise AnalysisError(f"grids cannot be matched: the without run has {int(ok.sum())} usable nodes")
        ao_i = _interp(xo[ok], yo[ok], ao[ok], xw, yw)
        ph = _interp(xo[ok], yo[ok], np.exp(1j * po[ok]), xw, yw)
        po_i = np.angle(ph)
        inside = np.isfinite(ao_i) & np.isfinite(xw)
        frac = inside.sum() / max(1, np.isfinite(xw).sum())
        if frac < min_overlap:
            raise AnalysisError(
                f"grids cannot be matched: {aw.shape[0]}x{aw.shape[1]} with-grid and "
                f"{ao.shape[0]}x{ao.shape[1]} without-grid overlap on {100 * frac:.0f} % of the nodes, "
                f"below the {100 * min_overlap:.0f} % limit"
            )
        interp = inside.astype(np.int8)
    with np.errstate(invalid="ignore", divide="ignore"):
        rao = np.where(ao_i > 0, aw / ao_i, np.nan)
    shift = np.angle(np.exp(1j * (pw - po_i)))
    return {
        "rao": rao,
        "phase_shift": shift,
        "x0": xw,
        "y0": yw,
        "amplitude_with": aw,
        "amplitude_without": ao_i,
        "interpolated": interp,
    }
