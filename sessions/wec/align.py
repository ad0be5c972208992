"""Position traces of two motion-capture systems brought into one world frame (thesis §4.4.1, "align in space").

The stereo rig's world frame is its calibration's; Qualisys' is its L-frame.  To compare an x, y or z trace
the reference markers are mapped into the stereo frame by the rigid transform that best takes them onto
the stereo markers (:func:`tankside.pipeline.wec.motion_compare.align_space`, Kabsch over every sample both
saw).  The time lag comes first, from a signal neither frame changes: the first principal component of the
stacked marker positions (a rigid change of frame rotates that stack orthogonally, so its principal scores
stay the same up to sign); of the lags found for either sign, the one whose rigid fit leaves the smaller
residual wins.  Markers are matched by order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tankside.pipeline.errors import WecError
from tankside.pipeline.types import Array
from tankside.pipeline.wec.motion_compare import align_space, estimate_lag
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.qtm import read_qtm_tsv
from tankside.sessions.wec.traces import Trace
from tankside.sessions.wec.tracks_nc import read_tracks


@dataclass
class Aligned:
    """Reference and measured traces of one coordinate, the lag (s) used, R (3, 3), t (3,) mm, fit RMS mm."""

    reference: Trace
    measured: Trace
    lag_s: float
    R: Array
    t_mm: Array
    rms_mm: float


def _principal_score(t: Array, xyz: Array) -> tuple[Array, Array]:
    """(t, score) of the samples where every marker was seen: the first principal component of the positions."""
    X = xyz.reshape(len(xyz), -1)
    ok = np.isfinite(X).all(axis=1)
    if ok.sum() < 8:
        raise ProductError(f"{int(ok.sum())} samples have every marker measured; need ≥ 8 to find the lag")
    Xc = X[ok] - X[ok].mean(axis=0)
    _u, _s, vt = np.linalg.svd(Xc, full_matrices=False)
    return t[ok], np.asarray(Xc @ vt[0], dtype=np.float64)


def _interp(t_new: Array, t: Array, xyz: Array) -> Array:
    out = np.full((t_new.size, *xyz.shape[1:]), np.nan)
    for k in range(xyz.shape[1]):
        for a in range(3):
            ok = np.isfinite(xyz[:, k, a])
            if ok.sum() >= 2:
                inside = (t_new >= t[ok][0]) & (t_new <= t[ok][-1])
                out[inside, k, a] = np.interp(t_new[inside], t[ok], xyz[ok, k, a])
    return out


def align_positions(
    tracks: str | Path, reference: str | Path, quantity: str, marker: int = 0, lag_s: float | None = None
) -> Aligned:
    """The ``quantity`` (x, y or z) of ``marker`` from TRACKS.nc and from a QTM 3D export mapped onto it."""
    if quantity not in ("x", "y", "z"):
        raise ProductError(f"space alignment applies to x, y or z positions, not {quantity!r}")
    if Path(reference).suffix.lower() != ".tsv":
        raise ProductError(f"{reference}: space alignment needs the reference markers' 3D positions (a QTM TSV)")
    tr = read_tracks(tracks)
    q = read_qtm_tsv(reference)
    n = tr.xyz.shape[1]
    if q.xyz.shape[1] != n:
        raise ProductError(
            f"{reference} holds {q.xyz.shape[1]} marker(s)/bodies, the tracks {n}: match them one to "
            "one (markers in the same order)"
        )
    if not 0 <= marker < n:
        raise ProductError(f"marker {marker} out of range (tracks hold {n})")
    try:
        if lag_s is None:
            tq, sq = _principal_score(q.t_s, q.xyz)
            ts, ss = _principal_score(tr.t_s, tr.xyz)
            lags = [estimate_lag(tq, sq, ts, sign * ss) for sign in (1.0, -1.0)]
        else:
            lags = [float(lag_s)]
        fits = []
        for lag in lags:
            ref = _interp(tr.t_s - lag, q.t_s, q.xyz)  # reference positions at the measured samples
            fits.append((*align_space(ref, tr.xyz), lag))
        R, t, rms, lag = min(fits, key=lambda f: f[2])
    except WecError as exc:
        raise ProductError(str(exc)) from None
    mapped = q.xyz @ R.T + t
    a = "xyz".index(quantity)
    return Aligned(
        reference=Trace(q.t_s, mapped[:, marker, a], "mm", f"{q.names[marker]} {quantity} (aligned)"),
        measured=Trace(tr.t_s, tr.xyz[:, marker, a], "mm", f"{quantity} of {tr.names[marker]}"),
        lag_s=lag,
        R=R,
        t_mm=t,
        rms_mm=rms,
    )
