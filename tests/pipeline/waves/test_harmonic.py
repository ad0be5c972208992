"""Harmonic fit: amplitude within 1 %, phase within 0.02 rad on analytic surfaces; window checks."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_runs import make_run, regular_wave
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.stereo.elevation import compute_elevation
from tankside.pipeline.waves.harmonic import harmonic_fit, unwrap_phase


@pytest.mark.parametrize(
    ("amp", "freq", "wavelength", "phi0", "noise"), [(3.0, 2.0, 350.0, 0.3, 0.05), (1.0, 1.5, 500.0, -2.0, 0.015)]
)
def test_amplitude_and_phase_recovered(amp: float, freq: float, wavelength: float, phi0: float, noise: float) -> None:
    """Every node within 1 % / 0.02 rad at a per-frame noise of 1.5-1.7 % of the amplitude."""
    k = 2 * np.pi / wavelength
    ds = make_run(regular_wave(amp, freq, k, phi0), noise_mm=noise, nan_fraction=0.03, seed=3)
    el = compute_elevation(ds.x.values, ds.y.values, ds.z.values, ds.time.values)
    fit = harmonic_fit(el.eta, ds.time.values, freq, (1.5, 5.0))
    assert np.nanmax(np.abs(fit.amplitude / amp - 1.0)) < 0.01
    dphi = np.angle(np.exp(1j * (fit.phase - (k * el.x0 + phi0))))
    assert np.nanmax(np.abs(dphi)) < 0.02
    assert np.nanmedian(fit.fit_residual) == pytest.approx(noise, rel=0.3)  # the noise level
    # phase grows along X: unwrapped phase slope is the wavenumber
    un = unwrap_phase(fit.phase)
    slope = np.polyfit(el.x0[13], un[13], 1)[0]
    assert slope == pytest.approx(k, rel=0.005)


def test_bad_window_and_frequency_are_refused() -> None:
    ds = make_run(regular_wave(1.0, 2.0, 0.01), duration_s=2.0)
    el = compute_elevation(ds.x.values, ds.y.values, ds.z.values, ds.time.values)
    t = ds.time.values
    with pytest.raises(AnalysisError, match=r"window 1:3 s lies outside the record 0:1\.99 s"):
        harmonic_fit(el.eta, t, 2.0, (1.0, 3.0))
    with pytest.raises(AnalysisError, match="at or above the Nyquist frequency 50 Hz"):
        harmonic_fit(el.eta, t, 55.0)
    with pytest.raises(AnalysisError, match=r"shorter than one period 0\.5 s"):
        harmonic_fit(el.eta, t, 2.0, (1.0, 1.2))
    with pytest.raises(AnalysisError, match="empty"):
        harmonic_fit(el.eta, t, 2.0, (1.5, 1.0))


def test_nodes_without_data_are_nan() -> None:
    ds = make_run(regular_wave(1.0, 2.0, 0.01))
    z = ds.z.values.copy()
    z[60:, 4, 7] = np.nan
    el = compute_elevation(ds.x.values, ds.y.values, z, ds.time.values)
    fit = harmonic_fit(el.eta, ds.time.values, 2.0, (1.5, 5.0))
    assert np.isnan(fit.amplitude[4, 7]) and fit.n_samples[4, 7] == 0
    assert np.isfinite(fit.amplitude[4, 8])
