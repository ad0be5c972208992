"""Wave-energy-converter analyses (thesis §4.4): free decay, regular-wave response, power, sea states.

Units: time s, angles rad inside (degrees only in user-facing text and eq. 4.10's deg/m), lengths mm
for traces (m where a formula needs SI), damping N·m·s/rad, stiffness N·m/rad, inertia kg·m², power W.

* **Free decay** (§4.4.2): extrema picked by prominence (``scipy.signal.find_peaks``), refined to
  sub-sample by a parabola; the half-cycle ranges |x_{i+1} − x_i| of x = A e^{−ζω_n t} cos(ω_d t + φ) + x₀
  fall by exactly e^{−ζω_n T_d/2} per half cycle whatever the offset x₀, so a log-linear fit of the
  ranges gives ζω_n, the extremum spacing gives T_d/2, and the logarithmic decrement δ = ζω_n T_d gives
  ζ = δ / √(4π² + δ²) (eq. 4.8), f_n = f_d / √(1 − ζ²); critical damping c_c = 2√(I k) (eq. 4.9).
* **RAO** (eq. 4.10): motion amplitude by harmonic fit (:mod:`tankside.pipeline.harmonic`) over the
  incoming wave amplitude from a probe, in deg/m.
* **Power** (eq. 4.11–4.13): P(t) = c θ̇² + k θ θ̇, mean over a window; Froude scaling to full scale.
* **Sea states** (eq. 4.1, Table 4.1): model/full-scale JONSWAP from :mod:`tankside.pipeline.spectra`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar
from scipy.signal import find_peaks

from .errors import AnalysisError, WecError
from .harmonic import harmonic_fit
from .spectra import jonswap_spectrum

Array = NDArray[np.float64]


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
        return d


def critical_damping(inertia: float, stiffness: float) -> float:
    """c_c = 2 √(I k) (eq. 4.9): inertia kg·m², stiffness N·m/rad → N·m·s/rad."""
    if not (inertia > 0 and stiffness > 0 and np.isfinite(inertia) and np.isfinite(stiffness)):
        raise WecError(f"inertia {inertia} kg·m² and stiffness {stiffness} N·m/rad must both be finite and > 0")
    return float(2.0 * np.sqrt(inertia * stiffness))


def _extrema(t: Array, x: Array, prominence: float) -> tuple[Array, Array]:
    """Alternating maxima/minima with prominence ≥ ``prominence``, each refined by a least-squares
    parabola over ±10 % of the typical half period (sub-sample time and value, robust to noise)."""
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
    h = max(1, round(0.1 * float(np.median(np.diff(sel)))))  # ±10 % of a half period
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


def free_decay(
    t_s: Array,
    x: Array,
    min_prominence: float | None = None,
    start_s: float | None = None,
    max_peaks: int | None = None,
    inertia: float | None = None,
    stiffness: float | None = None,
) -> DecayResult:
    """Damping ratio and frequencies of a free-decay trace x (T,) at times t_s (T,) (any unit).

    ``min_prominence`` defaults to 5 % of the trace's range after ``start_s``; ``max_peaks`` keeps the
    first extrema only (the later ones sink into noise).  ``peaks_used`` counts maxima and minima.
    """
    t, v = finite_trace(t_s, x)
    if start_s is not None:
        sel = t >= start_s
        t, v = t[sel], v[sel]
        if len(t) < 8:
            raise WecError(f"start {start_s} s leaves {len(t)} samples; need ≥ 8")
    span = float(v.max() - v.min())
    if span <= 0:
        raise WecError("trace is constant: no oscillation to analyse")
    prom = 0.05 * span if min_prominence is None else float(min_prominence)
    if prom <= 0:
        raise WecError(f"minimum prominence {prom} must be > 0 (trace units)")
    pt, pv = _extrema(t, v, prom)
    if max_peaks is not None:
        if max_peaks < 3:
            raise WecError(f"max_peaks {max_peaks} must be ≥ 3 (two half-cycles)")
        pt, pv = pt[:max_peaks], pv[:max_peaks]
    if len(pt) < 3:
        raise WecError(
            f"{len(pt)} extrema with prominence ≥ {prom:.4g} found; need ≥ 3 (lower --prominence or check the trace)"
        )
    ranges = np.abs(np.diff(pv))
    tr = pt[:-1]
    w = ranges / ranges.max()
    slope, _ = np.polyfit(tr, np.log(ranges), 1, w=w)
    half, _ = np.polyfit(np.arange(len(pt)), pt, 1)
    a = -float(slope)
    td = 2.0 * float(half)
    if not (a > 0 and td > 0):
        raise WecError(f"trace does not decay (decay rate {a:.4g} 1/s): not a free-decay test")
    delta = a * td
    zeta = delta / np.sqrt(4 * np.pi**2 + delta**2)
    fd = 1.0 / td
    res = DecayResult(
        damping_ratio=float(zeta),
        natural_frequency_hz=float(fd / np.sqrt(1 - zeta**2)),
        damped_frequency_hz=float(fd),
        log_decrement=float(delta),
        peaks_used=len(pt),
        peak_t_s=pt,
        peak_values=pv,
    )
    if inertia is not None or stiffness is not None:
        if inertia is None or stiffness is None:
            raise WecError("give both inertia (kg·m²) and stiffness (N·m/rad) for the critical damping")
        res.critical_damping = critical_damping(inertia, stiffness)
        res.damping = float(zeta * res.critical_damping)
    return res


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


def harmonic_amplitude_share(t_s: Array, x: Array, freq_hz: float,
                             window: tuple[float, float] | None = None) -> tuple[float, float]:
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
    best = minimize_scalar(lambda c: float(harmonic_fit(v.reshape(-1, 1, 1), t, c).fit_residual[0, 0]),
                           bounds=(max(f[k] - bin_hz, 0.5 * f[k]), f[k] + bin_hz), method="bounded",
                           options={"xatol": 1e-6})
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
