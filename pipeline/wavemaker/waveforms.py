"""Plunger trajectories x(t) for the wavemaker (mm, s; x = 0 at motion start, positive = plunger
moving into the water).  Every trajectory offers position, velocity and acceleration at any time in
[0, duration_s], analytic where the waveform is (regular, Stokes), a clamped cubic spline of a
dense series otherwise (solitary, JONSWAP, CSV).

Periodic waves follow the thesis' convention (eq. 2.18–2.22): the plunger starts at rest at one end
of its stroke, ``x = a (1 − cos ωt)`` for a regular wave of motion amplitude a (stroke 2a).
Ramps multiply by a raised-cosine envelope over whole extra cycles before and after.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline
from tankside.pipeline.errors import WaveformError
from tankside.pipeline.wavemaker.plunger_transfer import TransferTable
from tankside.pipeline.waves import stokes5
from tankside.pipeline.waves.spectra import jonswap_spectrum, random_phase_series

Arr = np.ndarray


@dataclass
class Trajectory:
    """A plunger trajectory; ``fns`` = (position, velocity, acceleration) callables of t (s)."""

    kind: str
    duration_s: float
    fns: tuple[Callable[[Arr], Arr], Callable[[Arr], Arr], Callable[[Arr], Arr]]
    params: dict[str, Any] = field(default_factory=dict)
    frequency_hz: float | None = None  # fundamental of a periodic wave
    harmonics_mm: tuple[float, ...] = ()  # b_n of x = E(t) Σ b_n (1 − cos nωt), periodic only
    ramp_cycles: int = 0
    cycles: int = 0

    def position(self, t: Arr) -> Arr:
        return self.fns[0](np.asarray(t, dtype=float))

    def velocity(self, t: Arr) -> Arr:
        return self.fns[1](np.asarray(t, dtype=float))

    def acceleration(self, t: Arr) -> Arr:
        return self.fns[2](np.asarray(t, dtype=float))

    @property
    def is_pure_regular(self) -> bool:
        """A single harmonic without ramps: the exact arccos step times (eq. 2.22) apply."""
        return len(self.harmonics_mm) == 1 and self.ramp_cycles == 0


def _envelope(t: Arr, total: float, ramp: float) -> tuple[Arr, Arr, Arr]:
    """Raised-cosine ramp up over [0, ramp] and down over [total − ramp, total]; E, E', E''."""
    e, d1, d2 = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
    if ramp <= 0:
        return e, d1, d2
    w = math.pi / ramp
    for mask, tau, sgn in ((t < ramp, t, 1.0), (t > total - ramp, total - t, -1.0)):
        e[mask] = 0.5 * (1 - np.cos(w * tau[mask]))
        d1[mask] = sgn * 0.5 * w * np.sin(w * tau[mask])
        d2[mask] = 0.5 * w * w * np.cos(w * tau[mask])
    return e, d1, d2


def periodic(
    kind: str, freq_hz: float, harmonics_mm: list[float], cycles: int, ramp_cycles: int, params: dict[str, Any]
) -> Trajectory:
    """x(t) = E(t) Σ_n b_n (1 − cos nωt) over ``cycles + 2 ramp_cycles`` periods."""
    if not (freq_hz > 0 and math.isfinite(freq_hz)):
        raise WaveformError(f"frequency {freq_hz} Hz must be finite and > 0 Hz")
    if cycles < 1 or ramp_cycles < 0:
        raise WaveformError(f"cycles {cycles} must be >= 1 and ramp {ramp_cycles} cycles >= 0")
    w = 2 * math.pi * freq_hz
    total = (cycles + 2 * ramp_cycles) / freq_hz
    ramp = ramp_cycles / freq_hz
    b = np.asarray(harmonics_mm, dtype=float)
    n = np.arange(1, b.size + 1, dtype=float)

    def parts(t: Arr) -> tuple[Arr, Arr, Arr]:
        ph = np.multiply.outer(t, n * w)
        return ((1 - np.cos(ph)) @ b, (np.sin(ph) * (n * w)) @ b, (np.cos(ph) * (n * w) ** 2) @ b)

    def pos(t: Arr) -> Arr:
        return _envelope(t, total, ramp)[0] * parts(t)[0]

    def vel(t: Arr) -> Arr:
        e, e1, _ = _envelope(t, total, ramp)
        p, p1, _ = parts(t)
        return e1 * p + e * p1

    def acc(t: Arr) -> Arr:
        e, e1, e2 = _envelope(t, total, ramp)
        p, p1, p2 = parts(t)
        return e2 * p + 2 * e1 * p1 + e * p2

    return Trajectory(kind, total, (pos, vel, acc), params, freq_hz, tuple(b.tolist()), ramp_cycles, cycles)


def regular(freq_hz: float, amp_mm: float, cycles: int, ramp_cycles: int = 0) -> Trajectory:
    """Regular wave: plunger motion amplitude ``amp_mm`` (stroke 2·amp), ``x = a (1 − cos ωt)``."""
    if not (amp_mm > 0 and math.isfinite(amp_mm)):
        raise WaveformError(f"amplitude {amp_mm} mm must be finite and > 0 mm")
    return periodic(
        "regular",
        freq_hz,
        [amp_mm],
        cycles,
        ramp_cycles,
        {"freq_hz": freq_hz, "amp_mm": amp_mm, "cycles": cycles, "ramp_cycles": ramp_cycles},
    )


def stokes(
    freq_hz: float, height_mm: float, depth_mm: float, cycles: int, ramp_cycles: int, height_per_stroke: float
) -> Trajectory:
    """Fifth-order Stokes wave (Fenton 1985) of height H; the plunger follows η(t) scaled by 1/(H/S)."""
    wave = stokes5.solve(height_mm, 1.0 / freq_hz, depth_mm)
    c, e, k = wave.coeffs, wave.eps, wave.k_rad_mm
    a = [
        (e + e**3 * c["B31"] - e**5 * (c["B53"] + c["B55"])) / k,
        (e**2 * c["B22"] + e**4 * c["B42"]) / k,
        (-(e**3) * c["B31"] + e**5 * c["B53"]) / k,
        e**4 * c["B44"] / k,
        e**5 * c["B55"] / k,
    ]
    # start at the trough (θ = π): η(π + ωt) − η(π) = Σ −(−1)^n a_n (1 − cos nωt)
    b = [-((-1) ** n) * a[n - 1] / height_per_stroke for n in range(1, 6)]
    return periodic(
        "stokes5",
        freq_hz,
        b,
        cycles,
        ramp_cycles,
        {
            "freq_hz": freq_hz,
            "wave_height_mm": height_mm,
            "depth_mm": depth_mm,
            "cycles": cycles,
            "ramp_cycles": ramp_cycles,
            "k_rad_mm": k,
            "eps": e,
            "height_per_stroke": height_per_stroke,
        },
    )


def from_samples(kind: str, t_s: Arr, x_mm: Arr, params: dict[str, Any]) -> Trajectory:
    """Clamped cubic spline (zero end velocity) through a series; t strictly increasing from 0."""
    t, x = np.asarray(t_s, dtype=float), np.asarray(x_mm, dtype=float)
    if t.ndim != 1 or t.shape != x.shape or t.size < 4:
        raise WaveformError(f"series needs matching 1-D t and x with >= 4 samples, got {t.shape}, {x.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise WaveformError("series holds non-finite values")
    if t[0] != 0 or np.any(np.diff(t) <= 0):
        raise WaveformError(f"series time must start at 0 s and increase strictly (starts at {t[0]} s)")
    if abs(x[0]) > 1e-9:
        raise WaveformError(f"series must start at 0 mm (plunger start position), starts at {x[0]} mm")
    sp = CubicSpline(t, x, bc_type="clamped")
    d1, d2 = sp.derivative(1), sp.derivative(2)
    return Trajectory(kind, float(t[-1]), (lambda tt: sp(tt), lambda tt: d1(tt), lambda tt: d2(tt)), params)


def solitary(
    height_mm: float, depth_mm: float, wedge_angle_deg: float, waterline_width_mm: float, fs_hz: float = 500.0
) -> Trajectory:
    """Solitary wave, Goring-style: the plunger's displaced volume per unit width
    ``V(s) = tanθ (s² + s b)`` follows the volume carried by ``η = H sech²(K(ct − X0))``,
    ``dV/dt = c η``, ``K = √(3H / 4d³)``, ``c = √(g(d + H))``; X0 puts η(0) at 0.1 % of H."""
    if not (0 < height_mm < 0.78 * depth_mm):
        raise WaveformError(f"solitary height {height_mm} mm must be in (0, {0.78 * depth_mm:.1f}) mm (0.78 d)")
    g = stokes5.G_MM_S2
    kk = math.sqrt(3 * height_mm / (4 * depth_mm**3))
    c = math.sqrt(g * (depth_mm + height_mm))
    x0 = math.acosh(math.sqrt(1000.0)) / kk
    dur = 2 * x0 / c
    t = np.arange(0.0, dur + 0.5 / fs_hz, 1.0 / fs_hz)
    vol = height_mm / kk * (np.tanh(kk * (c * t - x0)) + math.tanh(kk * x0))  # ∫ c η dt
    tan = math.tan(math.radians(wedge_angle_deg))
    b = waterline_width_mm
    s = (-b + np.sqrt(b * b + 4 * vol / tan)) / 2
    s -= s[0]
    return from_samples(
        "solitary",
        t,
        s,
        {"wave_height_mm": height_mm, "depth_mm": depth_mm, "stroke_mm": float(s[-1]), "celerity_mm_s": c},
    )


def jonswap(
    hs_mm: float,
    tp_s: float,
    duration_s: float,
    seed: int,
    transfer: TransferTable,
    depth_mm: float,
    gamma: float = 3.3,
    f_max_hz: float = 6.0,
    ramp_s: float | None = None,
    fs_hz: float = 100.0,
) -> Trajectory:
    """Irregular sea: JONSWAP (Hm0 = hs, Tp, γ) synthesised with random phases, each component's
    plunger amplitude = wave amplitude / (H/S)(f); raised-cosine taper of ``ramp_s`` (default 2 Tp)."""
    if duration_s <= 0 or tp_s <= 0 or hs_mm <= 0:
        raise WaveformError(f"JONSWAP needs hs > 0 mm, tp > 0 s, duration > 0 s; got {hs_mm}, {tp_s}, {duration_s}")
    ramp = 2 * tp_s if ramp_s is None else ramp_s
    if 2 * ramp >= duration_s:
        raise WaveformError(f"duration {duration_s} s is shorter than the two {ramp} s tapers")
    f = np.linspace(0.02, min(f_max_hz, 5.0 / tp_s, 0.45 * fs_hz), 1024)
    s_eta = jonswap_spectrum(f, hs_mm, tp_s, gamma)
    ratio = transfer.ratio(f, depth_mm)
    t, x = random_phase_series(f, s_eta / ratio**2, duration_s, fs_hz, seed)
    t = np.append(t, duration_s)
    x = np.append(x, 0.0)
    e = _envelope(t, duration_s, ramp)[0]
    x = x * e
    x[0] = 0.0
    return from_samples(
        "jonswap",
        t,
        x,
        {"hs_mm": hs_mm, "tp_s": tp_s, "gamma": gamma, "duration_s": duration_s, "seed": seed, "ramp_s": ramp},
    )


def from_csv(path: str | Path) -> Trajectory:
    """Custom plunger series from a CSV with header ``t_s,x_mm`` (``#`` comment lines allowed)."""
    rows: list[tuple[float, float]] = []
    with open(path, newline="") as fh:
        lines = [ln for ln in fh if not ln.lstrip().startswith("#") and ln.strip()]
    reader = csv.reader(lines)
    header = [h.strip() for h in next(reader, [])]
    if header[:2] != ["t_s", "x_mm"]:
        raise WaveformError(f"{path}: header must start with t_s,x_mm, found {','.join(header)}")
    for i, row in enumerate(reader, start=2):
        try:
            rows.append((float(row[0]), float(row[1])))
        except (ValueError, IndexError):
            raise WaveformError(f"{path}: line {i} is not two numbers: {row}") from None
    arr = np.array(rows, dtype=float).reshape(-1, 2)
    return from_samples("csv", arr[:, 0], arr[:, 1], {"file": str(path)})
