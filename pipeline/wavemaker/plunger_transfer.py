"""Paddle-to-wave transfer of the wedge plunger: wave height H per plunger stroke S.

Theory (thesis eq. 2.15–2.17, Sun et al. 2021): the plunger volume pushed per unit width over a
stroke S, ``V(S) = tanθ (S² + S b)`` (θ wedge angle, b wetted width at the initial submergence),
equals the crest volume of a linear wave ``η = H/2 cos(kx + φ)``, whose extreme is ``H/(2k)``
(eq. 2.17 at sin = 1); so ``H = 2 k tanθ (S² + S b)`` with k from linear dispersion.

Measured: a table of (frequency Hz, depth mm, H/S) pairs, interpolated linearly in frequency at the
nearest tabulated depth; the thesis found H ≈ S/2 (the default table).  Runs update it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tankside.pipeline.errors import WaveformError
from tankside.pipeline.waves.dispersion import wavenumber


def theory_height_mm(
    stroke_mm: float, freq_hz: float, depth_mm: float, wedge_angle_deg: float, waterline_width_mm: float
) -> float:
    """Wave height H (mm) of stroke S (mm) by eq. 2.17."""
    if stroke_mm < 0:
        raise WaveformError(f"stroke {stroke_mm} mm must be >= 0 mm")
    k = float(wavenumber(freq_hz, depth_mm))
    tan = math.tan(math.radians(wedge_angle_deg))
    return 2.0 * k * tan * (stroke_mm**2 + stroke_mm * waterline_width_mm)


def theory_stroke_mm(
    height_mm: float, freq_hz: float, depth_mm: float, wedge_angle_deg: float, waterline_width_mm: float
) -> float:
    """Stroke S (mm) that gives wave height H (mm) by eq. 2.17 (positive root of the quadratic)."""
    k = float(wavenumber(freq_hz, depth_mm))
    tan = math.tan(math.radians(wedge_angle_deg))
    q = height_mm / (2.0 * k * tan)
    b = waterline_width_mm
    # (-b + sqrt(b² + 4q)) / 2 written without the cancellation that makes it 0 for a small H
    return 2.0 * q / (b + math.sqrt(b * b + 4.0 * q))


@dataclass
class TransferTable:
    """Measured H/S ratios; ``points`` rows are (freq_hz, depth_mm, ratio)."""

    points: list[tuple[float, float, float]] = field(default_factory=lambda: [(1.0, 50.0, 0.5)])

    def ratio(self, freq_hz: float | np.ndarray, depth_mm: float) -> np.ndarray:
        """H/S at the given frequencies (Hz) for the tabulated depth nearest ``depth_mm``."""
        if not self.points:
            raise WaveformError("transfer table is empty")
        depths = sorted({p[1] for p in self.points})
        d = min(depths, key=lambda x: abs(x - depth_mm))
        rows = sorted((f, r) for f, dd, r in self.points if dd == d)
        fs = np.array([r[0] for r in rows])
        rs = np.array([r[1] for r in rows])
        return np.interp(np.asarray(freq_hz, dtype=float), fs, rs)

    def update(self, freq_hz: float, depth_mm: float, stroke_mm: float, measured_height_mm: float) -> None:
        """Record a run: replaces the entry at (freq, depth) with the measured H/S."""
        if stroke_mm <= 0 or measured_height_mm <= 0:
            raise WaveformError(f"stroke {stroke_mm} mm and height {measured_height_mm} mm must be > 0 mm")
        self.points = [p for p in self.points if not (p[0] == freq_hz and p[1] == depth_mm)]
        self.points.append((float(freq_hz), float(depth_mm), measured_height_mm / stroke_mm))
        self.points.sort()

    def save(self, path: str | Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(
            json.dumps({"columns": ["freq_hz", "depth_mm", "height_per_stroke"], "points": self.points}, indent=1)
        )
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> TransferTable:
        data = json.loads(Path(path).read_text())
        return cls([tuple(map(float, p)) for p in data["points"]])  # type: ignore[misc]
