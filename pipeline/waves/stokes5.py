"""Fifth-order Stokes waves after Fenton (1985), "A fifth-order Stokes theory for steady waves",
J. Waterway, Port, Coastal and Ocean Eng. 111(2), 216–234 (Table 1 expressions, with the B31
correction of Fenton 1990).  Only the surface elevation and the dispersion relation are needed here.

With ``S = sech(2kd)`` and the expansion parameter ``ε = kH/2``, the elevation about the mean level is
``kη = ε cos θ + ε² B22 cos 2θ + ε³ B31 (cos θ − cos 3θ) + ε⁴ (B42 cos 2θ + B44 cos 4θ)
+ ε⁵ (−(B53 + B55) cos θ + B53 cos 3θ + B55 cos 5θ)``, ``θ = kx − ωt`` (its odd terms keep the
crest-to-trough height exactly 2ε/k = H); with no current ``ω/√(gk) = C0 + ε² C2 + ε⁴ C4``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from tankside.pipeline.errors import WaveformError
from tankside.pipeline.waves.dispersion import wavenumber

G_MM_S2 = 9806.65
URSELL_MAX = 26.0  # Stokes expansions degrade beyond this Ursell number (Hedges 1995)


def coefficients(kd: float) -> dict[str, float]:
    """Fenton's B and C coefficients (dimensionless) at relative depth ``kd``."""
    if not (kd > 0 and math.isfinite(kd)):
        raise WaveformError(f"kd {kd} must be finite and > 0")
    S = 1.0 / math.cosh(2.0 * kd) if kd < 350 else 0.0
    coth = 1.0 / math.tanh(kd)
    c0 = math.sqrt(math.tanh(kd))
    return {
        "B22": coth * (1 + 2 * S) / (2 * (1 - S)),
        "B31": -3 * (1 + 3 * S + 3 * S**2 + 2 * S**3) / (8 * (1 - S) ** 3),
        "B42": coth * (6 - 26 * S - 182 * S**2 - 204 * S**3 - 25 * S**4 + 26 * S**5) / (6 * (3 + 2 * S) * (1 - S) ** 4),
        "B44": coth
        * (24 + 92 * S + 122 * S**2 + 66 * S**3 + 67 * S**4 + 34 * S**5)
        / (24 * (3 + 2 * S) * (1 - S) ** 4),
        "B53": 9
        * (132 + 17 * S - 2216 * S**2 - 5897 * S**3 - 6292 * S**4 - 2687 * S**5 + 194 * S**6 + 467 * S**7 + 82 * S**8)
        / (128 * (3 + 2 * S) * (4 + S) * (1 - S) ** 6),
        "B55": 5
        * (
            300
            + 1579 * S
            + 3176 * S**2
            + 2949 * S**3
            + 1188 * S**4
            + 675 * S**5
            + 1326 * S**6
            + 827 * S**7
            + 130 * S**8
        )
        / (384 * (3 + 2 * S) * (4 + S) * (1 - S) ** 6),
        "C0": c0,
        "C2": c0 * (2 + 7 * S**2) / (4 * (1 - S) ** 2),
        "C4": c0 * (4 + 32 * S - 116 * S**2 - 400 * S**3 - 71 * S**4 + 146 * S**5) / (32 * (1 - S) ** 5),
    }


@dataclass(frozen=True)
class StokesWave:
    """A solved fifth-order wave: height H (mm), period T (s), depth d (mm), k (rad/mm), ε."""

    height_mm: float
    period_s: float
    depth_mm: float
    k_rad_mm: float
    eps: float
    coeffs: dict[str, float]

    def eta(self, theta: np.ndarray) -> np.ndarray:
        """Elevation (mm) about the mean level at phase θ (rad); crest at θ = 0."""
        c, e, th = self.coeffs, self.eps, np.asarray(theta, dtype=float)
        k_eta = (
            e * np.cos(th)
            + e**2 * c["B22"] * np.cos(2 * th)
            + e**3 * c["B31"] * (np.cos(th) - np.cos(3 * th))
            + e**4 * (c["B42"] * np.cos(2 * th) + c["B44"] * np.cos(4 * th))
            + e**5 * (-(c["B53"] + c["B55"]) * np.cos(th) + c["B53"] * np.cos(3 * th) + c["B55"] * np.cos(5 * th))
        )
        return np.asarray(k_eta / self.k_rad_mm)


def solve(height_mm: float, period_s: float, depth_mm: float) -> StokesWave:
    """Wave number and ε of the fifth-order wave of height H, period T on depth d (no current)."""
    if not (height_mm > 0 and period_s > 0 and depth_mm > 0):
        raise WaveformError(f"Stokes wave needs H > 0 mm, T > 0 s, d > 0 mm; got {height_mm}, {period_s}, {depth_mm}")
    omega = 2 * math.pi / period_s

    def residual(k: float) -> float:
        c = coefficients(k * depth_mm)
        e = k * height_mm / 2
        return omega / math.sqrt(G_MM_S2 * k) - (c["C0"] + e**2 * c["C2"] + e**4 * c["C4"])

    k_lin = float(wavenumber(1.0 / period_s, depth_mm))
    ks = k_lin * np.linspace(0.5, 1.5, 81)
    res = np.array([residual(k) for k in ks])
    ok = np.isfinite(res[:-1]) & np.isfinite(res[1:]) & (np.sign(res[:-1]) != np.sign(res[1:]))
    if not ok.any():
        raise WaveformError(
            f"no fifth-order Stokes solution for H {height_mm} mm, T {period_s} s, "
            f"d {depth_mm} mm (too steep or too shallow)"
        )
    i = int(np.nonzero(ok)[0][0])
    k = float(brentq(residual, ks[i], ks[i + 1], xtol=1e-14))
    c = coefficients(k * depth_mm)
    eps = k * height_mm / 2
    length = 2 * math.pi / k
    ursell = height_mm * length**2 / depth_mm**3
    if k * height_mm / 2 > 0.3 or ursell > URSELL_MAX:
        raise WaveformError(
            f"Stokes fifth order is outside its validity: kH/2 = {k * height_mm / 2:.3f} "
            f"(limit 0.3), Ursell number HL²/d³ = {ursell:.1f} (limit {URSELL_MAX:g}; "
            "a cnoidal or solitary wave fits this long, high wave)"
        )
    return StokesWave(height_mm, period_s, depth_mm, k, eps, c)
