"""Comparison of a stereo-vision trace with a reference system's (Qualisys), thesis §4.4.1.

* time: the lag between the traces from the peak of their normalised cross-correlation over the whole
  overlap of the two clocks (they need not share a time zero), refined by least squares
  (:func:`find_lag`, which says how sure it is); ``lag_s`` > 0 means the measured trace S runs late:
  S(t) ≈ Q(t − lag_s);
* angles are unwrapped first (``period``), so a yaw crossing ±180° is one motion;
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
from scipy.optimize import minimize_scalar
from scipy.signal import correlate, correlation_lags
from tankside.pipeline.errors import WecError
from tankside.pipeline.types import Array
from tankside.pipeline.wec.analysis import finite_trace, noise_rms
from tankside.pipeline.wec.rigid_body import kabsch


@dataclass
class LagEstimate:
    """Lag of S behind Q (s) and how sure it is.

    ``correlation``: Pearson r of the two traces over their overlap at ``lag_s``; ``overlap_s`` that overlap;
    ``confidence`` "sure" when no other lag comes close, "ambiguous" when other lags fit as well (a periodic
    trace: they are ``candidates_s``, usually a period apart; the one with the most overlap is used), "none"
    when neither trace moves above its noise (nothing to align: the clocks are used as given, lag 0);
    ``runner_up_s``/``runner_up_correlation`` the best other peak of r (None when there is none).
    """

    lag_s: float
    correlation: float
    overlap_s: float
    confidence: str
    candidates_s: list[float]
    runner_up_s: float | None
    runner_up_correlation: float | None


MIN_LAG_CORRELATION = 0.5  # below this at the best lag the traces do not show one motion


def _uniform(t: Array, v: Array, dt: float) -> tuple[Array, Array]:
    """Values on t[0] + k·dt by linear interpolation, and a mask of the grid points within 1.5 native steps
    of a measured sample (gaps stay out of the correlation)."""
    g = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    step = float(np.median(np.diff(t)))
    k = np.clip(np.searchsorted(t, g), 1, len(t) - 1)
    near = np.minimum(np.abs(g - t[k - 1]), np.abs(t[k] - g))
    gap = (t[k] - t[k - 1]) > 1.5 * step
    w = ((near <= 1.5 * max(step, dt)) & ~gap).astype(np.float64)
    return np.interp(g, t, v), w


def find_lag(
    t_ref: Array, q: Array, t_meas: Array, s: Array, max_lag_s: float | None = None, min_overlap: float = 0.25
) -> LagEstimate:
    """Lag (s) of s behind q over the whole overlap of the two clocks, coarse to fine.

    Coarse: the Pearson correlation of the traces over their overlap at every shift of a common grid (the
    finer of the two sampling steps) for which at least ``min_overlap`` of the shorter record overlaps (and
    |lag| ≤ ``max_lag_s`` when given), by FFT with the gaps masked; the clocks need not overlap at all.
    Fine: the lag minimising the mean squared difference of the demeaned traces within ±3 grid steps.
    Lags whose misfit 1 − r is within twice the best one's (+ 0.002) are equally good: then the trace repeats
    itself (``confidence`` "ambiguous") and the one with the most overlap is taken.
    Raises :class:`WecError` when no shift overlaps enough or the traces are constant."""
    tq, q = finite_trace(t_ref, q, "reference")
    ts, s = finite_trace(t_meas, s, "measured")
    dt = min(float(np.median(np.diff(tq))), float(np.median(np.diff(ts))))
    a, wa = _uniform(ts, s, dt)
    b, wb = _uniform(tq, q, dt)
    if not (np.ptp(s) > 0 and np.ptp(q) > 0):
        raise WecError("a trace is constant: no lag can be found")
    a = (a - np.mean(a[wa > 0])) * wa
    b = (b - np.mean(b[wb > 0])) * wb

    def corr(x: Array, y: Array) -> Array:
        return np.asarray(correlate(x, y, mode="full", method="fft"), dtype=np.float64)

    n = np.rint(corr(wa, wb))
    sa, sb, sab = corr(a, wb), corr(wa, b), corr(a, b)
    saa, sbb = corr(a * a, wb), corr(wa, b * b)
    lags = (ts[0] - tq[0]) + correlation_lags(len(a), len(b), mode="full") * dt
    need = max(8.0, min_overlap * min(wa.sum(), wb.sum()))
    ok = n >= need
    if max_lag_s is not None:
        ok &= np.abs(lags) <= float(max_lag_s)
    if not ok.any():
        raise WecError(
            f"the traces overlap over {n.max() * dt:.3g} s at most (reference {tq[0]:g}:{tq[-1]:g} s, measured "
            f"{ts[0]:g}:{ts[-1]:g} s{'' if max_lag_s is None else f', |lag| ≤ {max_lag_s:g} s'}); need "
            f"{need * dt:.3g} s ({100 * min_overlap:.0f} % of the shorter record)"
        )
    with np.errstate(invalid="ignore", divide="ignore"):
        nn = np.maximum(n, 1.0)
        va, vb = saa - sa * sa / nn, sbb - sb * sb / nn
        r = (sab - sa * sb / nn) / np.sqrt(va * vb)
    r = np.where(ok & np.isfinite(r) & (va > 0) & (vb > 0), r, -np.inf)
    best = int(np.argmax(r))
    r_best = float(r[best])
    peaks = [int(i) for i in np.flatnonzero((r[1:-1] >= r[:-2]) & (r[1:-1] > r[2:])) + 1 if np.isfinite(r[i])]
    if best not in peaks:
        peaks.append(best)
    tol = 2.0 * (1.0 - r_best) + 0.002
    equal = sorted((i for i in peaks if 1.0 - r[i] <= tol), key=lambda i: (-n[i], abs(lags[i])))
    pick = equal[0]
    others = [i for i in peaks if abs(lags[i] - lags[pick]) > 3 * dt]
    runner = max(others, key=lambda i: r[i]) if others else None
    coarse = float(lags[pick])

    def mismatch(lag: float) -> float:  # mean squared difference of the demeaned traces at this lag
        tt = ts - lag
        m = (tt >= tq[0]) & (tt <= tq[-1])
        if m.sum() < 8:
            return float("inf")
        d = s[m] - np.interp(tt[m], tq, q)
        return float(np.mean((d - d.mean()) ** 2))

    fine = minimize_scalar(
        mismatch, bounds=(coarse - 3 * dt, coarse + 3 * dt), method="bounded", options={"xatol": 1e-4 * dt}
    )
    lag = float(fine.x) if np.isfinite(fine.fun) else coarse
    return LagEstimate(
        lag_s=lag,
        correlation=float(r[pick]),
        overlap_s=float(n[pick] * dt),
        confidence="ambiguous" if len(equal) > 1 else "sure",
        candidates_s=[float(lags[i]) for i in sorted(equal, key=lambda i: lags[i])] if len(equal) > 1 else [lag],
        runner_up_s=None if runner is None else float(lags[runner]),
        runner_up_correlation=None if runner is None else float(r[runner]),
    )


def _flat(x: Array) -> bool:
    """True when a trace's spread is within 3 × its noise: nothing there to align in time."""
    return float(np.std(x)) <= 3.0 * noise_rms(x)


def estimate_lag(t_ref: Array, q: Array, t_meas: Array, s: Array, max_lag_s: float | None = None) -> float:
    """Lag (s) of s behind q (:func:`find_lag`'s ``lag_s``)."""
    return find_lag(t_ref, q, t_meas, s, max_lag_s).lag_s


def unwrap_deg(values: Array, period: float = 360.0) -> Array:
    """Angles (deg) with the jumps of ±``period``/2 wrapping taken out, over the finite samples (NaN kept)."""
    v = np.asarray(values, dtype=np.float64).copy()
    ok = np.isfinite(v)
    if ok.sum() > 1:
        v[ok] = np.unwrap(v[ok], period=period)
    return v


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
    lag: LagEstimate | None = None  # None when the lag was given
    unwrapped: bool = False
    period_shift: float = 0.0  # multiple of the period taken off S (angles: 360° turns) after unwrapping

    def as_dict(self, unit: str = "mm") -> dict[str, object]:
        d: dict[str, object] = {
            "mean_percent_difference": self.mean_percent_difference,
            "sd_percent_difference": self.sd_percent_difference,
            f"rmse_{unit}": self.rmse,
            "lag_s": self.lag_s,
            "n_samples": self.n_samples,
            "n_percent_samples": self.n_percent,
            "offset": self.offset,
            "lag_source": "given" if self.lag is None else "found",
            "unwrapped": self.unwrapped,
            "period_shift": self.period_shift,
        }
        if self.lag is not None:
            r = self.lag.correlation
            d.update(
                {
                    "lag_correlation": r if np.isfinite(r) else None,
                    "lag_confidence": self.lag.confidence,
                    "lag_candidates_s": self.lag.candidates_s,
                    "lag_overlap_s": self.lag.overlap_s,
                    "lag_runner_up_s": self.lag.runner_up_s,
                    "lag_runner_up_correlation": self.lag.runner_up_correlation,
                }
            )
        return d


def compare_traces(
    t_ref: Array,
    q: Array,
    t_meas: Array,
    s: Array,
    lag_s: float | None = None,
    min_reference: float = 0.0,
    max_lag_s: float | None = None,
    remove_offset: bool = False,
    period: float | None = None,
) -> Comparison:
    """Align the reference (t_ref, q) to the measured (t_meas, s) in time and compute eq. 4.5–4.7.

    ``period`` (angles: 360 deg): both traces are unwrapped first (a yaw crossing ±180° is one motion, not a
    jump), and S is moved by the whole number of periods that brings it nearest Q.  A lag found here must
    reach a correlation of :data:`MIN_LAG_CORRELATION`, else the traces are refused as not one motion."""
    if period is not None:
        q, s = unwrap_deg(q, period), unwrap_deg(s, period)
    tq, qq = finite_trace(t_ref, q, "reference")
    ts, ss = finite_trace(t_meas, s, "measured")
    est = None
    if lag_s is None and _flat(qq) and _flat(ss):
        # nothing moves but noise (e.g. the distance of two markers on one rigid body): no lag to find, none needed
        est = LagEstimate(0.0, float("nan"), 0.0, "none", [0.0], None, None)
        lag = 0.0
    elif lag_s is None:
        est = find_lag(tq, qq, ts, ss, max_lag_s)
        if est.correlation < MIN_LAG_CORRELATION:
            raise WecError(
                f"the traces do not show one motion: their best correlation is {est.correlation:.3f} "
                f"(at a lag of {est.lag_s:.4g} s over {est.overlap_s:.3g} s), below "
                f"{MIN_LAG_CORRELATION}; check the quantity, the body and the files"
            )
        lag = est.lag_s
    else:
        lag = float(lag_s)
    tt = ts - lag  # reference time of each measured sample
    inside = (tt >= tq[0]) & (tt <= tq[-1])
    if inside.sum() < 8:
        raise WecError(f"after a lag of {lag:.4g} s the traces share {int(inside.sum())} samples; need ≥ 8")
    qa = np.interp(tt[inside], tq, qq)
    shift = 0.0
    if period is not None:
        shift = float(period * np.round(np.mean(ss[inside] - qa) / period))
        ss = ss - shift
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
        lag=est,
        unwrapped=period is not None,
        period_shift=shift,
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
