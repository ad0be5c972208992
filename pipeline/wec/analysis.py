"""Wave-energy-converter analyses (thesis §4.4): free decay, regular-wave response, power, sea states.

Units: time s, angles rad inside (degrees only in user-facing text and eq. 4.10's deg/m), lengths mm
for traces (m where a formula needs SI), damping N·m·s/rad, stiffness N·m/rad, inertia kg·m², power W.

* **Free decay** (§4.4.2): start at the release and prominence above the noise found when not given;
  extrema picked by prominence (``scipy.signal.find_peaks``), refined to
  sub-sample by a parabola; the half-cycle ranges |x_{i+1} − x_i| of x = A e^{−ζω_n t} cos(ω_d t + φ) + x₀
  fall by exactly e^{−ζω_n T_d/2} per half cycle whatever the offset x₀, so a log-linear fit of the
  ranges gives ζω_n, the extremum spacing gives T_d/2, and the logarithmic decrement δ = ζω_n T_d gives
  ζ = δ / √(4π² + δ²) (eq. 4.8), f_n = f_d / √(1 − ζ²); critical damping c_c = 2√(I k) (eq. 4.9).  No number
  leaves before the quality gate (:class:`DecayGate`: cycles, shrinking swings, envelope and model fit R², one
  frequency, noise floor) passed; a refusal carries the measured figures.
* **RAO** (eq. 4.10): motion amplitude by harmonic fit (:mod:`tankside.pipeline.waves.harmonic`) over the
  incoming wave amplitude from a probe, in deg/m.
* **Power** (eq. 4.11–4.13): P(t) = c θ̇² + k θ θ̇, mean over a window; Froude scaling to full scale.
* **Sea states** (eq. 4.1, Table 4.1): model/full-scale JONSWAP from :mod:`tankside.pipeline.waves.spectra`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import find_peaks
from tankside.pipeline.errors import AnalysisError, WecError
from tankside.pipeline.types import Array
from tankside.pipeline.waves.harmonic import harmonic_fit
from tankside.pipeline.waves.spectra import jonswap_spectrum


def finite_trace(t_s: Array, x: Array, name: str = "trace") -> tuple[Array, Array]:
    """The finite samples of a time series: t (s) and values, checked (equal lengths, ≥ 8 finite samples, time
    strictly increasing); errors name the trace."""
    t = np.asarray(t_s, dtype=np.float64).ravel()
    v = np.asarray(x, dtype=np.float64).ravel()
    if t.shape != v.shape:
        raise WecError(f"{name}: time ({t.size} samples) and values ({v.size} samples) differ in length")
    ok = np.isfinite(t) & np.isfinite(v)
    if ok.sum() < 8:
        raise WecError(f"{name}: {int(ok.sum())} finite samples; need ≥ 8")
    t, v = t[ok], v[ok]
    if np.any(np.diff(t) <= 0):
        raise WecError(f"{name}: time must increase strictly (s)")
    return t, v


# --- free decay -------------------------------------------------------------------------------
@dataclass(frozen=True)
class DecayGate:
    """What a trace must show before :func:`free_decay` returns numbers (every limit is reported when broken).

    ``min_extrema`` maxima and minima (4: one and a half cycles), log-linear envelope fit R² ≥ ``min_envelope_r2``,
    no half-cycle range growing by more than the noise allows and the last range at most ``max_range_ratio`` of
    the first (the ranges shrink), half-periods within ``max_half_period_cv`` of each other (one frequency), the
    damped-sinusoid fit explaining ``min_model_r2`` of the variance, every range used at least ``noise_ranges`` ×
    the noise RMS (extrema below that floor are dropped, not used), and the damping ratio's 1σ relative
    uncertainty (the noise carried through the envelope fit, or the fit's own scatter when larger) at most
    ``max_zeta_uncertainty``."""

    min_extrema: int = 4
    min_envelope_r2: float = 0.9
    max_range_ratio: float = 0.9
    max_half_period_cv: float = 0.15
    min_model_r2: float = 0.9
    noise_ranges: float = 10.0
    max_zeta_uncertainty: float = 0.05


@dataclass
class DecayQuality:
    """The figures the gate judged (trace units for ``noise_rms``; s for times)."""

    extrema: int
    cycles: float
    envelope_r2: float
    growing_ranges: int
    range_ratio: float
    half_period_cv: float
    model_r2: float
    zeta_uncertainty: float
    noise_rms: float
    smallest_range_to_noise: float
    dropped_extrema: int
    start_s: float
    start_auto: bool
    prominence: float
    prominence_auto: bool

    def as_dict(self) -> dict[str, object]:
        """JSON-ready (a figure that is not finite, e.g. range/noise of a noiseless trace, is None)."""
        return {
            k: ((float(v) if np.isfinite(v) else None) if isinstance(v, float | np.floating) else v)
            for k, v in self.__dict__.items()
        }


class DecayRefused(WecError):
    """The trace is not a clean free decay; ``quality`` holds the measured figures, ``failed`` what broke."""

    def __init__(self, message: str, quality: DecayQuality | None, failed: list[str]) -> None:
        super().__init__(message)
        self.quality, self.failed = quality, failed


@dataclass
class DecayResult:
    """Free-decay result; ``critical_damping`` and ``damping`` (ζ c_c) only when I and k are given."""

    damping_ratio: float
    natural_frequency_hz: float
    damped_frequency_hz: float
    log_decrement: float
    peaks_used: int
    peak_t_s: Array
    peak_values: Array
    critical_damping: float | None = None
    damping: float | None = None
    quality: DecayQuality | None = None

    def as_dict(self) -> dict[str, object]:
        d: dict[str, object] = {
            "damping_ratio": self.damping_ratio,
            "natural_frequency_hz": self.natural_frequency_hz,
            "damped_frequency_hz": self.damped_frequency_hz,
            "log_decrement": self.log_decrement,
            "peaks_used": self.peaks_used,
            "peak_t_s": [float(v) for v in self.peak_t_s],
            "peak_values": [float(v) for v in self.peak_values],
        }
        if self.critical_damping is not None:
            d["critical_damping"] = self.critical_damping
            d["damping"] = self.damping
        if self.quality is not None:
            d["quality"] = self.quality.as_dict()
        return d


def critical_damping(inertia: float, stiffness: float) -> float:
    """c_c = 2 √(I k) (eq. 4.9): inertia kg·m², stiffness N·m/rad → N·m·s/rad."""
    if not (inertia > 0 and stiffness > 0 and np.isfinite(inertia) and np.isfinite(stiffness)):
        raise WecError(f"inertia {inertia} kg·m² and stiffness {stiffness} N·m/rad must both be finite and > 0")
    return float(2.0 * np.sqrt(inertia * stiffness))


def noise_rms(x: Array) -> float:
    """RMS of the white noise on a smooth trace: the MAD of its third differences (a motion sampled ≥ 10× faster
    than it changes contributes almost nothing to them) scaled to a Gaussian σ (√20 · 0.6745)."""
    d3 = np.diff(np.asarray(x, dtype=np.float64), 3)
    d3 = d3[np.isfinite(d3)]
    if d3.size < 4:
        return 0.0
    return float(np.median(np.abs(d3 - np.median(d3))) / 0.6745 / np.sqrt(20.0))


def _extrema(t: Array, x: Array, prominence: float) -> tuple[Array, Array]:
    """Alternating maxima/minima with prominence ≥ ``prominence``, each refined by a least-squares
    parabola over ±25 % of the typical half period (sub-sample time and value; the wide fit averages
    the noise out instead of keeping the noisiest sample)."""
    hi, _ = find_peaks(x, prominence=prominence)
    lo, _ = find_peaks(-x, prominence=prominence)
    idx = np.concatenate([hi, lo])
    kind = np.concatenate([np.ones(len(hi)), -np.ones(len(lo))])
    order = np.argsort(idx)
    idx, kind = idx[order], kind[order]
    keep: list[int] = []
    for j in range(len(idx)):  # enforce alternation: keep the more extreme of two of a kind in a row
        if keep and kind[keep[-1]] == kind[j]:
            if kind[j] * x[idx[j]] > kind[j] * x[idx[keep[-1]]]:
                keep[-1] = j
        else:
            keep.append(j)
    sel = idx[keep]
    if len(sel) < 2:
        return t[sel], x[sel]
    h = max(1, round(0.25 * float(np.median(np.diff(sel)))))  # ±25 % of a half period
    pt, pv = t[sel].astype(np.float64), x[sel].astype(np.float64)
    for j, i in enumerate(sel):
        lo_i, hi_i = max(0, i - h), min(len(x), i + h + 1)
        if hi_i - lo_i < 3:
            continue
        tt = t[lo_i:hi_i] - t[i]
        c2, c1, c0 = np.polyfit(tt, x[lo_i:hi_i], 2)
        if c2 * kind[keep][j] >= 0:  # not curved like an extremum of this kind: keep the sample
            continue
        tv = -c1 / (2 * c2)
        if abs(tv) <= tt.max() - tt.min():
            pt[j], pv[j] = t[i] + tv, c0 - c1 * c1 / (4 * c2)
    return pt, pv


def _auto_start(t: Array, v: Array, prominence: float) -> float:
    """Start of the free decay: at the extremum where the largest swing begins (the release), or the next one
    when that extremum sits on a hold (its swing takes over 1.3 × the typical half period), minus a quarter of
    a half period so that the extremum itself is inside the window.  The record's start when there is none."""
    pt, pv = _extrema(t, v, prominence)
    if len(pt) < 3:
        return float(t[0])
    k = int(np.argmax(np.abs(np.diff(pv))))
    gaps = np.diff(pt)
    half = float(np.median(gaps[k + 1 :])) if k + 1 < len(gaps) else float(np.median(gaps))
    if gaps[k] > 1.3 * half and k + 1 < len(pt):
        k += 1
    return max(float(t[0]), float(pt[k]) - 0.25 * half)


def _model_r2(t: Array, v: Array, t0: float, t1: float, a: float, fd: float) -> float:
    """R² of the damped sinusoid A e^{−a(t−t0)} cos(2π f (t−t0) + φ) + c fitted (a, f refined) over [t0, t1]."""
    from scipy.optimize import least_squares

    m = (t >= t0) & (t <= t1)
    tt, y = t[m] - t0, v[m]
    if tt.size < 8:
        return 0.0

    def linear(p: Array) -> tuple[Array, Array]:
        e = np.exp(-p[0] * tt)
        M = np.column_stack([e * np.cos(2 * np.pi * p[1] * tt), e * np.sin(2 * np.pi * p[1] * tt), np.ones_like(tt)])
        coef, *_ = np.linalg.lstsq(M, y, rcond=None)
        return M @ coef - y, coef

    fit = least_squares(lambda p: linear(p)[0], x0=[a, fd], x_scale=[max(a, 1e-3), fd])
    res = linear(fit.x)[0]
    tot = float(np.sum((y - y.mean()) ** 2))
    return float(1.0 - np.sum(res**2) / tot) if tot > 0 else 0.0


def free_decay(
    t_s: Array,
    x: Array,
    min_prominence: float | None = None,
    start_s: float | None = None,
    max_peaks: int | None = None,
    inertia: float | None = None,
    stiffness: float | None = None,
    gate: DecayGate | None = None,
) -> DecayResult:
    """Damping ratio and frequencies of a free-decay trace x (T,) at times t_s (T,) (any unit), or a refusal.

    ``start_s`` defaults to the release (:func:`_auto_start`); ``min_prominence`` to the larger of 5 % of the
    trace's range after the start and 10 × its noise RMS (:func:`noise_rms`); extrema whose half-cycle range
    falls below ``gate.noise_ranges`` × the noise are dropped (the tail sinks into noise); ``max_peaks`` keeps
    the first extrema only.  ``peaks_used`` counts maxima and minima.  Before any number is returned the trace
    must pass ``gate`` (:class:`DecayGate`); otherwise :class:`DecayRefused` says which figures failed, with their
    measured values and limits (``quality`` on the result holds the same figures when it passes).
    """
    g = gate or DecayGate()
    t0, v0 = finite_trace(t_s, x)
    sigma = noise_rms(v0)
    span0 = float(v0.max() - v0.min())
    if span0 <= 0:
        raise WecError("trace is constant: no oscillation to analyse")
    if start_s is not None:
        res = _decay_from(t0, v0, float(start_s), False, sigma, min_prominence, max_peaks, g)
    else:
        found = _auto_start(t0, v0, max(0.05 * span0, 10 * sigma) if min_prominence is None else min_prominence)
        try:
            res = _decay_from(t0, v0, found, True, sigma, min_prominence, max_peaks, g)
        except DecayRefused as exc:
            if found <= t0[0] or (exc.quality is not None and exc.quality.extrema >= g.min_extrema):
                raise
            # too few extrema after the start found: judge the whole record instead (its figures say more)
            res = _decay_from(t0, v0, float(t0[0]), True, sigma, min_prominence, max_peaks, g)
    if inertia is not None or stiffness is not None:
        if inertia is None or stiffness is None:
            raise WecError("give both inertia (kg·m²) and stiffness (N·m/rad) for the critical damping")
        res.critical_damping = critical_damping(inertia, stiffness)
        res.damping = float(res.damping_ratio * res.critical_damping)
    return res


def _decay_from(
    t: Array,
    v: Array,
    start_s: float,
    auto_start: bool,
    sigma: float,
    min_prominence: float | None,
    max_peaks: int | None,
    g: DecayGate,
) -> DecayResult:
    """:func:`free_decay` from ``start_s`` on (the gate applied)."""
    sel = t >= start_s
    t, v = t[sel], v[sel]
    if len(t) < 8:
        raise WecError(f"start {start_s} s leaves {len(t)} samples; need ≥ 8")
    span = float(v.max() - v.min())
    if span <= 0:
        raise WecError(f"trace is constant after {start_s:g} s: no oscillation to analyse")
    prom = max(0.05 * span, 10 * sigma) if min_prominence is None else float(min_prominence)
    if prom <= 0:
        raise WecError(f"minimum prominence {prom} must be > 0 (trace units)")
    pt, pv = _extrema(t, v, prom)
    if max_peaks is not None:
        if max_peaks < 3:
            raise WecError(f"max_peaks {max_peaks} must be ≥ 3 (two half-cycles)")
        pt, pv = pt[:max_peaks], pv[:max_peaks]
    dropped = 0
    if len(pt) >= 2 and sigma > 0:  # the tail below the noise floor is noise, not decay
        low = np.flatnonzero(np.abs(np.diff(pv)) < g.noise_ranges * sigma)
        if low.size:
            dropped = len(pt) - int(low[0]) - 1
            pt, pv = pt[: int(low[0]) + 1], pv[: int(low[0]) + 1]
    if len(pt) < 3:
        raise DecayRefused(
            f"not a free decay: {len(pt)} extrema with prominence ≥ {prom:.4g} found above the noise floor "
            f"({g.noise_ranges:g} × noise RMS {sigma:.3g}) after {start_s:.4g} s; need ≥ {max(3, g.min_extrema)}"
            + ("" if min_prominence is not None else " (give --prominence to change the threshold)"),
            None,
            ["extrema"],
        )
    ranges = np.abs(np.diff(pv))
    tr = pt[:-1]
    w = ranges / ranges.max()
    (slope, icpt) = np.polyfit(tr, np.log(ranges), 1, w=w)
    half, _ = np.polyfit(np.arange(len(pt)), pt, 1)
    a = -float(slope)
    td = 2.0 * float(half)
    resid = np.log(ranges) - (slope * tr + icpt)
    lr = np.log(ranges)
    env_r2 = float(1.0 - np.sum(resid**2) / np.sum((lr - lr.mean()) ** 2)) if len(lr) > 2 and np.ptp(lr) > 0 else 0.0
    gaps = np.diff(pt)
    cv = float(np.std(gaps) / np.mean(gaps)) if len(gaps) > 1 else 0.0
    growing = int(np.sum(np.diff(ranges) > 6.0 * max(sigma, 1e-12)))
    ratio = float(ranges[-1] / ranges[0])
    # 1σ of the decay rate: each extremum is a parabola vertex over m samples (σ_vertex ≈ σ √(9/4m)), a range the
    # difference of two; weighted through the log-linear fit — or the fit's own scatter where that is larger
    dt = float(np.median(np.diff(t)))
    m = 2 * max(1, round(0.25 * float(np.median(gaps)) / dt)) + 1 if len(gaps) else 3
    sig_log = np.sqrt(2.0) * sigma * np.sqrt(2.25 / m) / ranges
    wt = 1.0 / np.maximum(sig_log, 1e-12) ** 2
    tb = float(np.sum(wt * tr) / np.sum(wt))
    se_a = float(1.0 / np.sqrt(np.sum(wt * (tr - tb) ** 2))) if len(tr) > 1 else float("inf")
    if len(tr) > 3:
        se_a = max(se_a, float(np.sqrt(np.sum(resid**2) / (len(tr) - 2) / np.sum((tr - tr.mean()) ** 2))))
    zeta_unc = se_a / a if a > 0 else float("inf")
    model_r2 = _model_r2(t, v, float(pt[0]), float(pt[-1]), max(a, 1e-6), 1.0 / td) if td > 0 else 0.0
    q = DecayQuality(
        extrema=len(pt),
        cycles=(len(pt) - 1) / 2.0,
        envelope_r2=env_r2,
        growing_ranges=growing,
        range_ratio=ratio,
        half_period_cv=cv,
        model_r2=model_r2,
        zeta_uncertainty=zeta_unc,
        noise_rms=sigma,
        smallest_range_to_noise=float(ranges.min() / sigma) if sigma > 0 else float("inf"),
        dropped_extrema=dropped,
        start_s=float(start_s),
        start_auto=auto_start,
        prominence=prom,
        prominence_auto=min_prominence is None,
    )
    failed: list[str] = []
    if len(pt) < g.min_extrema:
        failed.append(f"{len(pt)} extrema ({q.cycles:g} cycles), need ≥ {g.min_extrema}")
    if not (a > 0 and td > 0) or ratio > g.max_range_ratio:
        failed.append(f"the swings do not shrink (last range {ratio:.0%} of the first, limit {g.max_range_ratio:.0%})")
    if growing:
        failed.append(f"{growing} of {len(ranges) - 1} successive swings grow by more than 6 × noise RMS (limit 0)")
    if len(ranges) > 2 and env_r2 < g.min_envelope_r2:
        failed.append(f"envelope fit R² {env_r2:.3f} (need ≥ {g.min_envelope_r2:g})")
    if cv > g.max_half_period_cv:
        failed.append(f"half-periods vary by {cv:.0%} (limit {g.max_half_period_cv:.0%}: one frequency)")
    if model_r2 < g.min_model_r2:
        failed.append(f"a damped sinusoid explains {model_r2:.3f} of the variance (need ≥ {g.min_model_r2:g})")
    if a > 0 and zeta_unc > g.max_zeta_uncertainty:
        failed.append(
            f"the damping ratio is uncertain by ±{zeta_unc:.0%} (1σ, from noise RMS {sigma:.3g} over "
            f"{len(ranges)} swings; limit {g.max_zeta_uncertainty:.0%})"
        )
    if failed:
        raise DecayRefused(
            "not a free decay: "
            + "; ".join(failed)
            + f" [{len(pt)} extrema from {pt[0]:.4g} to {pt[-1]:.4g} s, start {start_s:.4g} s"
            + (" (found)" if auto_start else "")
            + f", prominence {prom:.4g}, noise RMS {sigma:.3g}"
            + (f", {dropped} extrema below the noise floor dropped" if dropped else "")
            + "]",
            q,
            failed,
        )
    delta = a * td
    zeta = delta / np.sqrt(4 * np.pi**2 + delta**2)
    fd = 1.0 / td
    return DecayResult(
        damping_ratio=float(zeta),
        natural_frequency_hz=float(fd / np.sqrt(1 - zeta**2)),
        damped_frequency_hz=float(fd),
        log_decrement=float(delta),
        peaks_used=len(pt),
        peak_t_s=pt,
        peak_values=pv,
        quality=q,
    )


def pto_damping(results: dict[str, DecayResult], reference: str) -> dict[str, dict[str, float | None]]:
    """PTO damping of each test as total minus the no-PTO ``reference`` test (Table 4.2).

    Returns per test ``pto_damping_ratio`` and, when the critical damping is known, ``pto_damping``
    (N·m·s/rad) = (ζ − ζ_ref) c_c.
    """
    if reference not in results:
        raise WecError(f"reference test {reference!r} not among {sorted(results)}")
    z0 = results[reference].damping_ratio
    out: dict[str, dict[str, float | None]] = {}
    for name, r in results.items():
        dz = r.damping_ratio - z0
        c = None if r.critical_damping is None else dz * r.critical_damping
        out[name] = {"pto_damping_ratio": dz, "pto_damping": c}
    return out


# --- regular waves ----------------------------------------------------------------------------
def response_amplitude(t_s: Array, x: Array, freq_hz: float, window: tuple[float, float] | None = None) -> float:
    """Amplitude (units of x) of the harmonic at ``freq_hz`` over ``window`` (s), by least squares."""
    return harmonic_amplitude_share(t_s, x, freq_hz, window)[0]


def harmonic_amplitude_share(
    t_s: Array, x: Array, freq_hz: float, window: tuple[float, float] | None = None
) -> tuple[float, float]:
    """Amplitude A (units of x) of the harmonic at ``freq_hz`` over ``window`` (s), and the share of the trace's
    variance about its mean that it explains, (A²/2) / (A²/2 + r²) with r the fit's RMS residual: near 1 for a
    regular wave, near 0 for still water, noise or a free decay."""
    t, v = finite_trace(t_s, x)
    try:
        fit = harmonic_fit(v.reshape(-1, 1, 1), t, freq_hz, window)
    except AnalysisError as exc:
        raise WecError(str(exc)) from exc
    a, r = float(fit.amplitude[0, 0]), float(fit.fit_residual[0, 0])
    power = 0.5 * a * a
    return a, (power / (power + r * r) if power + r * r > 0 else 0.0)


def dominant_frequency(t_s: Array, x: Array, fmin_hz: float = 0.0) -> float:
    """Frequency (Hz) of the strongest harmonic of a trace: the periodogram peak above ``fmin_hz`` (the trace
    resampled uniformly, demeaned, Hann-windowed, zero-padded 16×), refined to the frequency whose
    least-squares harmonic fit (with mean and trend) leaves the smallest residual within ± one bin."""
    t, v = finite_trace(t_s, x)
    dt = float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1], dt)
    u = np.interp(grid, t, v)
    u = (u - u.mean()) * np.hanning(u.size)
    n = 16 * u.size
    f = np.fft.rfftfreq(n, dt)
    p = np.abs(np.fft.rfft(u, n))
    p[f <= max(fmin_hz, 1.0 / (t[-1] - t[0]))] = 0.0  # below one cycle per record: the trend, not a wave
    if not p.any():
        raise WecError(f"no harmonic above {fmin_hz:g} Hz in a {t[-1] - t[0]:.3g} s trace")
    k = int(np.argmax(p))
    bin_hz = 1.0 / (t[-1] - t[0])
    best = minimize_scalar(
        lambda c: float(harmonic_fit(v.reshape(-1, 1, 1), t, c).fit_residual[0, 0]),
        bounds=(max(f[k] - bin_hz, 0.5 * f[k]), f[k] + bin_hz),
        method="bounded",
        options={"xatol": 1e-6},
    )
    return float(best.x)


def pitch_rao(
    t_s: Array,
    pitch_rad: Array,
    t_probe_s: Array,
    eta_mm: Array,
    freq_hz: float,
    window: tuple[float, float] | None = None,
) -> dict[str, float]:
    """Pitch RAO (eq. 4.10) in deg/m: pitch amplitude (deg) over incoming wave amplitude (m) at ``freq_hz``."""
    pitch_amp = float(np.degrees(response_amplitude(t_s, pitch_rad, freq_hz, window)))
    wave_amp_m = response_amplitude(t_probe_s, eta_mm, freq_hz, window) / 1000.0
    if not wave_amp_m > 0:
        raise WecError(f"incoming wave amplitude {wave_amp_m * 1000:.4g} mm must be > 0 mm")
    return {
        "freq_hz": float(freq_hz),
        "pitch_amplitude_deg": pitch_amp,
        "wave_amplitude_m": wave_amp_m,
        "rao_deg_per_m": pitch_amp / wave_amp_m,
    }


# --- power and scaling ------------------------------------------------------------------------
#: Froude-scaling exponents: full = model · λ^e (· density ratio where mass is involved).
FROUDE_EXPONENTS: dict[str, tuple[float, bool]] = {
    "length": (1.0, False),
    "time": (0.5, False),
    "frequency": (-0.5, False),
    "angle": (0.0, False),
    "velocity": (0.5, False),
    "angular_velocity": (-0.5, False),
    "mass": (3.0, True),
    "force": (3.0, True),
    "torque": (4.0, True),
    "power": (3.5, True),
    "energy": (4.0, True),
    "inertia": (5.0, True),
    "rotational_damping": (4.5, True),
    "rotational_stiffness": (4.0, True),
    "linear_damping": (2.5, True),
    "linear_stiffness": (2.0, True),
}


def froude_scale(value: float | Array, quantity: str, scale: float, density_ratio: float = 1.0) -> float | Array:
    """Model → full scale by Froude similarity (scale λ = full / model length, e.g. 10 for 1:10)."""
    if quantity not in FROUDE_EXPONENTS:
        raise WecError(f"unknown quantity {quantity!r}; one of {sorted(FROUDE_EXPONENTS)}")
    if not (scale > 0 and np.isfinite(scale)):
        raise WecError(f"scale factor {scale} must be finite and > 0")
    e, massive = FROUDE_EXPONENTS[quantity]
    return value * scale**e * (density_ratio if massive else 1.0)


def instantaneous_power(t_s: Array, theta: Array, damping: float, stiffness: float = 0.0) -> Array:
    """P(t) = c θ̇² + k θ θ̇ (eq. 4.13), W, for θ in rad (c N·m·s/rad, k N·m/rad) or m (c N·s/m, k N/m)."""
    t, th = finite_trace(t_s, theta)
    if not (damping >= 0 and np.isfinite(damping)):
        raise WecError(f"damping {damping} must be finite and ≥ 0")
    rate = np.gradient(th, t)
    return np.asarray(damping * rate**2 + stiffness * th * rate, dtype=np.float64)


def mean_power(t_s: Array, power_w: Array, window: tuple[float, float] | None = None) -> float:
    """Mean of P over ``window`` (s): ∫P dt / (t1 − t0), trapezoid rule."""
    t, p = finite_trace(t_s, power_w)
    t0, t1 = (float(t[0]), float(t[-1])) if window is None else (float(window[0]), float(window[1]))
    if not t0 < t1:
        raise WecError(f"window {t0:g}:{t1:g} s is empty (start must precede end)")
    if t0 < t[0] - 1e-9 or t1 > t[-1] + 1e-9:
        raise WecError(f"window {t0:g}:{t1:g} s lies outside the record {t[0]:g}:{t[-1]:g} s")
    grid = np.concatenate([[t0], t[(t > t0) & (t < t1)], [t1]])
    vals = np.interp(grid, t, p)
    return float(np.sum(0.5 * (vals[1:] + vals[:-1]) * np.diff(grid)) / (t1 - t0))


# --- sea states -------------------------------------------------------------------------------
def sea_state(hs_full_m: float, tp_full_s: float, scale: float) -> dict[str, float]:
    """Model-scale Hs and Tp of a full-scale sea state (Table 4.1): H_m = H_f / λ, T_m = T_f / √λ."""
    if not (hs_full_m > 0 and tp_full_s > 0):
        raise WecError(f"Hs {hs_full_m} m and Tp {tp_full_s} s must be > 0")
    hs_m = float(froude_scale(hs_full_m, "length", 1 / scale))
    tp_m = float(froude_scale(tp_full_s, "time", 1 / scale))
    return {"hs_full_m": hs_full_m, "tp_full_s": tp_full_s, "hs_model_m": hs_m, "tp_model_s": tp_m}


def sea_state_spectrum(f_hz: Array, hs_m: float, tp_s: float, gamma: float = 3.3) -> Array:
    """JONSWAP S(f) in mm²/Hz for Hs (m) and Tp (s) (eq. 4.1 with σ 0.07/0.09), via spectra.jonswap_spectrum."""
    return jonswap_spectrum(np.asarray(f_hz, dtype=np.float64), hs_m * 1000.0, tp_s, gamma=gamma)
