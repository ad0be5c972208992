"""A floating body in the virtual flume: a float pitching about a hinge, carrying sticker markers (thesis ch. 4).

The float is the 1:10 WEC of chapter 4 reduced to what the cameras see: markers fixed on a body that
rotates about a hinge axis parallel to world Y (across the flume) through ``hinge_mm``.  Pitch θ (rad) is
positive for a rotation by the right-hand rule about +Y (the Qualisys R = Rx·Ry·Rz convention of
:func:`tankside.pipeline.wec.rigid_body.rotation_from_angles`, roll = yaw = 0).

Motions (``motion``):

* ``"decay"``: held at ``pitch0_deg`` until ``release_s``, then the free decay of a linear damped
  oscillator released from rest, θ(τ) = θ₀ e^(−ζω_n τ) (cos ω_d τ + ζ/√(1−ζ²) sin ω_d τ), τ = t − release,
  ω_d = ω_n √(1−ζ²) — the case of §4.4.2 whose logarithmic decrement gives ζ exactly;
* ``"regular"``: still until ``start_s``, then θ = A sin(2π f (t − start) + φ) with a one-period cosine
  ramp on A (a forced response to a regular wave; A = ``rao_deg_per_mm`` × the wave amplitude).

World mm; marker positions in the body frame are relative to the hinge at zero pitch.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from tankside.pipeline.types import Array
from tankside.pipeline.wec.rigid_body import rotation_from_angles

from ..errors import FlumeError

#: Four sticker markers on the float's deck (body frame, mm from the hinge): not collinear, ≥ 30 mm apart.
DECK_MARKERS: tuple[tuple[float, float, float], ...] = (
    (-45.0, -30.0, 18.0),
    (50.0, -25.0, 22.0),
    (40.0, 35.0, 15.0),
    (-35.0, 30.0, 25.0),
)


@dataclass(frozen=True)
class PitchingBody:
    """Markers on a float pitching about a Y-parallel hinge (see the module notes).  Angles in degrees,
    frequencies in Hz, times in s, positions in mm."""

    motion: str = "decay"
    hinge_mm: tuple[float, float, float] = (0.0, 0.0, 50.0)  # on the still-water surface of the flume
    markers_mm: tuple[tuple[float, float, float], ...] = DECK_MARKERS
    pitch0_deg: float = 8.0
    damping_ratio: float = 0.06
    natural_hz: float = 1.2
    release_s: float = 0.5
    freq_hz: float = 1.0
    amplitude_deg: float = 3.0
    phase_rad: float = 0.0
    start_s: float = 0.5

    def __post_init__(self) -> None:
        if self.motion not in ("decay", "regular"):
            raise FlumeError(f"body motion {self.motion!r} must be 'decay' or 'regular'")
        if not 0.0 <= self.damping_ratio < 1.0:
            raise FlumeError(f"damping ratio {self.damping_ratio} must be in [0, 1) (under-damped decay)")
        if not (self.natural_hz > 0 and self.freq_hz > 0):
            raise FlumeError(f"frequencies must be > 0 Hz (natural {self.natural_hz} Hz, forcing {self.freq_hz} Hz)")
        if not abs(self.pitch0_deg) < 60 or not abs(self.amplitude_deg) < 60:
            raise FlumeError(f"pitch {self.pitch0_deg}° / amplitude {self.amplitude_deg}° must stay under 60°")
        if len(self.markers_mm) < 1:
            raise FlumeError("a body needs at least one marker")

    @property
    def damped_hz(self) -> float:
        return self.natural_hz * float(np.sqrt(1.0 - self.damping_ratio**2))

    def pitch_rad(self, t: ArrayLike) -> Array:
        """Pitch θ (rad) at times t (s), any shape."""
        t = np.asarray(t, dtype=np.float64)
        if self.motion == "decay":
            tau = np.maximum(t - self.release_s, 0.0)
            z, wn = self.damping_ratio, 2 * np.pi * self.natural_hz
            wd = wn * np.sqrt(1 - z**2)
            shape = np.exp(-z * wn * tau) * (np.cos(wd * tau) + z / np.sqrt(1 - z**2) * np.sin(wd * tau))
            return np.asarray(np.deg2rad(self.pitch0_deg) * shape, dtype=np.float64)
        tau = np.maximum(t - self.start_s, 0.0)
        ramp = np.where(tau * self.freq_hz < 1.0, 0.5 - 0.5 * np.cos(np.pi * tau * self.freq_hz), 1.0)
        theta = np.deg2rad(self.amplitude_deg) * ramp * np.sin(2 * np.pi * self.freq_hz * tau + self.phase_rad)
        return np.asarray(np.where(t > self.start_s, theta, 0.0), dtype=np.float64)

    def markers(self, t: float) -> Array:
        """World positions (N, 3) mm of the markers at time t (s)."""
        R = rotation_from_angles(0.0, float(self.pitch_rad(t)), 0.0)
        return np.asarray(np.asarray(self.markers_mm, dtype=np.float64) @ R.T + np.asarray(self.hinge_mm), np.float64)

    def describe(self) -> dict[str, Any]:
        """The parameters as plain JSON values (stored with a recorded run)."""
        d = asdict(self)
        d["markers_mm"] = [list(m) for m in self.markers_mm]
        d["hinge_mm"] = list(self.hinge_mm)
        return d
