"""Known free surfaces η(x, y, t) for the virtual flume (thesis §2.4.1 virtual experiment).

Every surface is a callable ``eta(x_mm, y_mm, t_s) -> z_mm`` on broadcastable arrays, in the world
frame (X along the flume away from the wavemaker, Y across, Z up, still water at Z = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from tankside.pipeline.types import Array
from tankside.pipeline.waves.dispersion import G_MM_S2
from tankside.pipeline.waves.dispersion import group_celerity as _group_celerity
from tankside.pipeline.waves.dispersion import wavenumber as _wavenumber

from ..errors import FlumeError


class Surface:
    """Base class: a still surface at Z = ``level_mm``."""

    level_mm: float = 0.0

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        x = np.asarray(x, dtype=np.float64)
        return np.full(np.broadcast(x, np.asarray(y)).shape, self.level_mm)

    def describe(self) -> dict[str, object]:
        return {"type": type(self).__name__}


@dataclass
class Still(Surface):
    """Flat water at ``level_mm``."""

    level_mm: float = 0.0

    def describe(self) -> dict[str, object]:
        return {"type": "still", "level_mm": self.level_mm}


@dataclass
class RegularWave(Surface):
    """Linear regular wave a cos(k·(x, y) − ωt + φ) travelling at ``direction_deg`` from +X.

    ``start_x_mm``: when set, the wave front reaches x = start_x_mm at t = ``start_t_s`` and the surface
    ahead of it is still (a sharp front, so early frames are still water as in the thesis' runs).
    """

    amplitude_mm: float = 1.5
    freq_hz: float = 2.0
    depth_mm: float = 50.0
    direction_deg: float = 0.0
    phase_rad: float = 0.0
    start_x_mm: float | None = None
    start_t_s: float = 0.0

    @property
    def k(self) -> float:
        """Linear-theory wavenumber (rad/mm) for the frequency and depth."""
        return float(_wavenumber(self.freq_hz, self.depth_mm))

    @property
    def celerity_mm_s(self) -> float:
        return 2 * np.pi * self.freq_hz / self.k

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        th = np.deg2rad(self.direction_deg)
        k, w = self.k, 2 * np.pi * self.freq_hz
        arg = k * (x * np.cos(th) + y * np.sin(th)) - w * t + self.phase_rad
        eta = self.amplitude_mm * np.cos(arg)
        if self.start_x_mm is not None:
            front = self.start_x_mm + self.celerity_mm_s * (t - self.start_t_s)
            eta = np.where(x <= front, eta, 0.0)
        return np.asarray(eta, dtype=np.float64)

    def describe(self) -> dict[str, object]:
        return {
            "type": "regular",
            "amplitude_mm": self.amplitude_mm,
            "freq_hz": self.freq_hz,
            "depth_mm": self.depth_mm,
            "direction_deg": self.direction_deg,
        }


@dataclass
class FocusedWave(RegularWave):
    """A regular wave whose amplitude is multiplied by a Gaussian gain field, as over a submerged lens.

    gain(x, y) = 1 + ``gain_peak`` · exp(−r² / (2 ``radius_mm``²)), r measured from (``cx_mm``, ``cy_mm``);
    the phase is delayed by ``phase_lag_rad`` · (gain − 1) / gain_peak.  The exact field is :meth:`gain`.
    """

    gain_peak: float = 0.8
    radius_mm: float = 60.0
    cx_mm: float = 0.0
    cy_mm: float = 0.0
    phase_lag_rad: float = 0.5

    def gain(self, x: ArrayLike, y: ArrayLike) -> Array:
        r2 = (np.asarray(x, dtype=np.float64) - self.cx_mm) ** 2 + (np.asarray(y, dtype=np.float64) - self.cy_mm) ** 2
        return np.asarray(1.0 + self.gain_peak * np.exp(-r2 / (2 * self.radius_mm**2)), dtype=np.float64)

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        g = self.gain(x, y)
        lag = self.phase_lag_rad * (g - 1.0) / max(self.gain_peak, 1e-12)
        th = np.deg2rad(self.direction_deg)
        arg = self.k * (x * np.cos(th) + y * np.sin(th)) - 2 * np.pi * self.freq_hz * t + self.phase_rad - lag
        return np.asarray(self.amplitude_mm * g * np.cos(arg), dtype=np.float64)

    def describe(self) -> dict[str, object]:
        d = super().describe()
        d.update(type="focused", gain_peak=self.gain_peak, radius_mm=self.radius_mm)
        return d


@dataclass
class PlannedWave(RegularWave):
    """A regular wave that a wavemaker at x = ``start_x_mm`` makes while it plays a plan.

    The motion starts at ``start_t_s`` and lasts ``duration_s``, with raised-cosine ramps of ``ramp_s`` at
    both ends (as :func:`tankside.pipeline.waveforms.periodic` shapes the plunger).  That envelope travels
    down the flume at the group celerity: a point at x sees it ``(x − start_x_mm) / c_g`` later, so the water
    is still before the front arrives and again once the tail has passed.  Upstream of the wavemaker (x <
    ``start_x_mm``) the water stays still.  :meth:`envelope` gives the factor (0 … 1) on its own.
    """

    start_x_mm: float | None = -400.0
    ramp_s: float = 0.0
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        if self.duration_s <= 0 or self.ramp_s < 0 or 2 * self.ramp_s > self.duration_s + 1e-9:
            raise FlumeError(
                f"planned wave: duration {self.duration_s} s must be > 0 s and hold both {self.ramp_s} s ramps"
            )

    @property
    def group_celerity_mm_s(self) -> float:
        return float(_group_celerity(self.freq_hz, self.depth_mm))

    def envelope(self, x: ArrayLike, t: float) -> Array:
        """The plan's amplitude factor (0 … 1) at positions x (mm) and time t (s)."""
        x = np.asarray(x, dtype=np.float64)
        x0 = 0.0 if self.start_x_mm is None else self.start_x_mm
        tau = t - self.start_t_s - (x - x0) / self.group_celerity_mm_s
        e = np.where((tau >= 0) & (tau <= self.duration_s) & (x >= x0), 1.0, 0.0)
        if self.ramp_s > 0:
            up = np.clip(tau / self.ramp_s, 0.0, 1.0)
            down = np.clip((self.duration_s - tau) / self.ramp_s, 0.0, 1.0)
            e = e * 0.5 * (1 - np.cos(np.pi * np.minimum(up, down)))
        return np.asarray(e, dtype=np.float64)

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        th = np.deg2rad(self.direction_deg)
        x0 = 0.0 if self.start_x_mm is None else self.start_x_mm
        arg = self.k * ((x - x0) * np.cos(th) + y * np.sin(th)) - 2 * np.pi * self.freq_hz * (t - self.start_t_s)
        return np.asarray(self.amplitude_mm * self.envelope(x, t) * np.cos(arg + self.phase_rad), dtype=np.float64)

    def describe(self) -> dict[str, object]:
        d = super().describe()
        d.update(
            type="planned",
            start_x_mm=self.start_x_mm,
            start_t_s=self.start_t_s,
            ramp_s=self.ramp_s,
            duration_s=self.duration_s,
        )
        return d


@dataclass
class SolitaryWave(Surface):
    """Boussinesq solitary wave H sech²(K (x − x0 − c t)), K = √(3H / 4h³), c = √(g (h + H))."""

    height_mm: float = 5.0
    depth_mm: float = 50.0
    x0_mm: float = -400.0

    def __post_init__(self) -> None:
        if not 0 < self.height_mm < 0.78 * self.depth_mm:
            raise FlumeError(
                f"solitary wave height {self.height_mm} mm must be between 0 and the breaking limit "
                f"{0.78 * self.depth_mm:.1f} mm (0.78 × depth)"
            )

    @property
    def celerity_mm_s(self) -> float:
        return float(np.sqrt(G_MM_S2 * (self.depth_mm + self.height_mm)))

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        K = np.sqrt(3 * self.height_mm / (4 * self.depth_mm**3))
        xi = x - self.x0_mm - self.celerity_mm_s * t
        return np.asarray(self.height_mm / np.cosh(K * xi) ** 2 + 0.0 * y, dtype=np.float64)

    def describe(self) -> dict[str, object]:
        return {"type": "solitary", "height_mm": self.height_mm, "depth_mm": self.depth_mm}
