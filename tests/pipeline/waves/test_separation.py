"""Incident/reflected separation on an analytic partial standing wave; ill-conditioned spacings refused."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.waves.dispersion import wavenumber
from tankside.pipeline.waves.separation import separate

FS, F, H = 100.0, 2.0, 50.0


def _probes(x: np.ndarray, a_i: float, a_r: float) -> np.ndarray:
    t = np.arange(400) / FS  # 4 s = 8 periods: F falls on an FFT bin
    k = float(wavenumber(F, H))
    om = 2 * np.pi * F
    return a_i * np.cos(om * t[:, None] - k * x[None]) + a_r * np.cos(om * t[:, None] + k * x[None] + 0.7)


@pytest.mark.parametrize("x", [np.array([300.0, 370.0]), np.array([300.0, 340.0, 395.0, 460.0])])
def test_separation_recovers_incident_and_reflected(x: np.ndarray) -> None:
    sep = separate(_probes(x, 2.0, 0.6), x, FS, H, (1.9, 2.1))
    i = int(np.argmin(np.abs(sep.freq_hz - F)))
    assert sep.incident_mm[i] == pytest.approx(2.0, rel=1e-6)
    assert sep.reflected_mm[i] == pytest.approx(0.6, rel=1e-6)
    assert sep.reflection_coefficient[i] == pytest.approx(0.3, rel=1e-6)


def test_ill_conditioned_spacings_are_refused() -> None:
    half = np.pi / float(wavenumber(F, H))  # half a wavelength, mm
    x2 = np.array([300.0, 300.0 + half])
    with pytest.raises(AnalysisError, match="ill-conditioned at 2 Hz"):
        separate(_probes(x2, 2.0, 0.6), x2, FS, H, (1.9, 2.1))
    x3 = np.array([300.0, 300.0 + half, 300.0 + 2 * half])
    with pytest.raises(AnalysisError, match="condition number"):
        separate(_probes(x3, 2.0, 0.6), x3, FS, H, (1.9, 2.1))
