"""Comparison of a stereo-vision trace with a reference system's (Qualisys), thesis §4.4.1.

* time: the lag between the traces from the peak of their cross-correlation on a common uniform grid
  (parabolic sub-sample refinement); ``lag_s`` > 0 means the measured trace S runs late:
  S(t) ≈ Q(t − lag_s);
* space: a rigid transform taking reference positions onto measured ones (Kabsch over every sample
  both saw), for position traces; distances between markers need none;
* statistics on the measured samples, reference interpolated there after the lag:
  percentage difference |Q − S| / |Q| · 100 (eq. 4.5), its mean (eq. 4.6) and standard deviation,
  RMSE √(mean (Q − S)²) (eq. 4.7).  Samples with |Q| ≤ ``min_reference`` are left out of the
  percentages (a percentage of ~0 is meaningless) but kept in the RMSE;
* zero: with ``remove_offset`` the mean difference S − Q is taken off S first (``offset``): two systems
  that define a body's zero angle differently (QTM's body definition, the stereo body's first frame) agree
  up to that constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar
from scipy.signal import correlate, correlation_lags

from .errors import WecError
from .rigid_body import kabsch
from .wec import finite_trace

Array = NDArray[np.float64]


def estimate_lag(t_ref: Array, q: Array, t_meas: Array, s: Array, max_lag_s: float | None = None) -> float:
    """Lag (s) of s behind q: cross-correlation peak within ±``max_lag_s`` (default: a quarter of the
    overlap; the biased estimate, so that of a periodic trace's equal peaks the smallest lag wins),
    refined by minimising the squared difference of the demeaned traces within ±3 samples."""
    tq, q = finite_trace(t_ref, q, "reference")
    ts, s = finite_trace(t_meas, s, "measured")
    dt = min(float(np.median(np.diff(tq))), float(np.median(np.diff(ts))))
    lo, hi = max(tq[0], ts[0]), min(tq[-1], ts[-1])
    if hi - lo < 8 * dt:
        raise WecError(
            f"the traces overlap over {max(hi - lo, 0):.3g} s only (reference {tq[0]:g}:{tq[-1]:g} s, "
            f"measured {ts[0]:g}:{ts[-1]:g} s)"
        )
    grid = np.arange(lo, hi, dt)
    a = np.interp(grid, ts, s)
    b = np.interp(grid, tq, q)
    a, b = a - a.mean(), b - b.mean()
    if not (np.any(a) and np.any(b)):
        raise WecError("a trace is constant over the overlap: no lag can be found")
    c = correlate(a, b, mode="full", method="fft")
    lags = correlation_lags(len(a), len(b), mode="full")
    limit = (hi - lo) / 4 if max_lag_s is None else float(max_lag_s)
    c = np.where(np.abs(lags * dt) <= limit, c, -np.inf)
    coarse = float(lags[int(np.argmax(c))] * dt)

    def mismatch(lag: float) -> float:  # mean squared difference of the demeaned traces at this lag
        tt = ts - lag
        m = (tt >= tq[0]) & (tt <= tq[-1])
        if m.sum() < 8:
            return float("inf")
        d = s[m] - np.interp(tt[m], tq, q)
        return float(np.mean((d - d.mean()) ** 2))

    best = minimize_scalar(
        mismatch, bounds=(coarse - 3 * dt, coarse + 3 * dt), method="bounded", options={"xatol": 1e-4 * dt}
    )
    return float(best.x) if np.isfinite(best.fun) else coarse


@dataclass
class Comparison:
    """Eq. 4.5–4.7 statistics and the aligned traces (t_s, reference, measured, difference = S − Q)."""

    mean_percent_difference: float
    sd_percent_difference: float
    rmse: float
    lag_s: float
    n_samples: int
    n_percent: int
    offset: float
    t_s: Array
    reference: Array
    measured: Array

    def as_dict(self, unit: str = "mm") -> dict[str, float | int]:
        return {
            "mean_percent_difference": self.mean_percent_difference,
            "sd_percent_difference": self.sd_percent_difference,
            f"rmse_{unit}": self.rmse,
            "lag_s": self.lag_s,
            "n_samples": self.n_samples,
            "n_percent_samples": self.n_percent,
            "offset": self.offset,
        }


def compare_traces(
    t_ref: Array,
    q: Array,
    t_meas: Array,
    s: Array,
    lag_s: float | None = None,
    min_reference: float = 0.0,
    max_lag_s: float | None = None,
    remove_offset: bool = False,
) -> Comparison:
    """Align the reference (t_ref, q) to the measured (t_meas, s) in time and compute eq. 4.5–4.7."""
    tq, qq = finite_trace(t_ref, q, "reference")
    ts, ss = finite_trace(t_meas, s, "measured")
    lag = estimate_lag(tq, qq, ts, ss, max_lag_s) if lag_s is None else float(lag_s)
    tt = ts - lag  # reference time of each measured sample
    inside = (tt >= tq[0]) & (tt <= tq[-1])
    if inside.sum() < 8:
        raise WecError(f"after a lag of {lag:.4g} s the traces share {int(inside.sum())} samples; need ≥ 8")
    qa = np.interp(tt[inside], tq, qq)
    offset = float(np.mean(ss[inside] - qa)) if remove_offset else 0.0
    sa = ss[inside] - offset
    diff = sa - qa
    rmse = float(np.sqrt(np.mean(diff**2)))
    use = np.abs(qa) > min_reference
    if use.sum() == 0:
        raise WecError(f"no reference sample exceeds |Q| > {min_reference} (percentages undefined)")
    pct = np.abs(diff[use]) / np.abs(qa[use]) * 100.0
    return Comparison(
        mean_percent_difference=float(pct.mean()),
        sd_percent_difference=float(pct.std(ddof=1)) if len(pct) > 1 else 0.0,
        rmse=rmse,
        lag_s=lag,
        n_samples=int(inside.sum()),
        n_percent=int(use.sum()),
        offset=offset,
        t_s=ts[inside],
        reference=qa,
        measured=sa,
    )


def align_space(reference_xyz: Array, measured_xyz: Array) -> tuple[Array, Array, float]:
    """Rigid transform (R, t, rms mm) with measured ≈ R · reference + t over every sample both saw.

    Both (T, N, 3) mm on the same time base (resample first); markers in the same order.
    """
    A = np.asarray(reference_xyz, dtype=np.float64).reshape(-1, 3)
    B = np.asarray(measured_xyz, dtype=np.float64).reshape(-1, 3)
    if A.shape != B.shape:
        raise WecError(
            f"reference {np.shape(reference_xyz)} and measured {np.shape(measured_xyz)} positions differ in shape"
        )
    ok = np.isfinite(A).all(axis=1) & np.isfinite(B).all(axis=1)
    if ok.sum() < 3:
        raise WecError(f"{int(ok.sum())} positions seen by both systems; need ≥ 3 to align them in space")
    return kabsch(A[ok], B[ok])
