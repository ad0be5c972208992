"""JONSWAP generator, random-phase synthesis and spectral parameters (cross-checked with MHKiT)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from tankside.pipeline.errors import SpectrumError
from tankside.pipeline.waves.spectra import (
    jonswap_spectrum,
    random_phase_series,
    spectral_moment,
    spectral_parameters,
    welch_spectrum,
)

G = 9806.65


def _independent_jonswap(f: np.ndarray, hm0: float, tp: float, gamma: float) -> np.ndarray:
    """Goda's (1988) JONSWAP with its approximate level, written separately from the module."""
    beta = 0.0624 / (0.230 + 0.0336 * gamma - 0.185 / (1.9 + gamma)) * (1.094 - 0.01915 * np.log(gamma))
    fp = 1.0 / tp
    sig = np.where(f <= fp, 0.07, 0.09)
    peak = gamma ** np.exp(-((f / fp - 1.0) ** 2) / (2.0 * sig**2))
    return beta * hm0**2 * tp**-4 * f**-5 * np.exp(-1.25 * (tp * f) ** -4) * peak


@pytest.mark.parametrize("gamma", [1.0, 3.3, 7.0])
def test_jonswap_hm0_is_exact_and_shape_matches_goda(gamma: float) -> None:
    f = np.linspace(0.02, 6.0, 3000)
    s = jonswap_spectrum(f, 24.0, 0.8, gamma=gamma)
    assert 4.0 * np.sqrt(spectral_moment(f, s, 0)) == pytest.approx(24.0, rel=1e-12)
    ref = _independent_jonswap(f, 24.0, 0.8, gamma)
    # same shape; Goda's level is fitted to H1/3, which lies a few % below Hm0
    assert np.allclose(s / s.max(), ref / ref.max(), rtol=1e-9, atol=1e-12)
    assert np.sqrt(np.trapezoid(ref, f) / np.trapezoid(s, f)) == pytest.approx(1.0, abs=0.05)
    assert f[np.argmax(s)] == pytest.approx(1.25, abs=f[1] - f[0])


def test_jonswap_against_mhkit_with_explicit_gamma() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        resource = pytest.importorskip("mhkit.wave.resource")
    import xarray as xr

    f = np.linspace(0.05, 5.0, 1000)
    mine = jonswap_spectrum(f, 30.0, 1.2, gamma=3.3)
    ds = resource.jonswap_spectrum(f, 1.2, 0.030, gamma=3.3, to_pandas=False)
    theirs = np.asarray(ds.to_dataarray()).squeeze() * 1e6  # m^2/Hz -> mm^2/Hz
    assert np.allclose(mine / mine.max(), theirs / theirs.max(), rtol=1e-9, atol=1e-12)
    da = xr.DataArray(mine, dims=["Frequency"], coords={"Frequency": f})
    kw = {"frequency_dimension": "Frequency", "to_pandas": False}
    p = spectral_parameters(f, mine)
    assert p.hm0_mm == pytest.approx(float(resource.significant_wave_height(da, **kw)), rel=1e-4)
    assert p.te_s == pytest.approx(float(resource.energy_period(da, **kw)), rel=1e-4)
    assert p.tm02_s == pytest.approx(float(resource.average_zero_crossing_period(da, **kw)), rel=1e-4)
    assert p.tp_s == pytest.approx(float(resource.peak_period(da, **kw)), rel=1e-6)


def test_parameters_of_a_known_two_line_spectrum() -> None:
    # two narrow bins: moments follow in closed form from the bin energies
    f = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    s = np.array([0.0, 4.0, 0.0, 1.0, 0.0])  # mm^2/Hz, trapezoid bin width 0.5 Hz
    m0 = 0.5 * (4.0 + 1.0)
    m_1 = 0.5 * (4.0 / 0.5 + 1.0 / 1.5)
    m2 = 0.5 * (4.0 * 0.25 + 1.0 * 2.25)
    p = spectral_parameters(f, s)
    assert p.hm0_mm == pytest.approx(4 * np.sqrt(m0))
    assert p.te_s == pytest.approx(m_1 / m0)
    assert p.tm02_s == pytest.approx(np.sqrt(m0 / m2))
    assert p.tp_s == pytest.approx(2.0)


def test_random_phase_series_reproduces_the_spectrum() -> None:
    f = np.arange(0, 1001) * (1.0 / 200.0)  # df = 1/T so the series is periodic over 200 s
    s = jonswap_spectrum(f, 20.0, 1.0, gamma=3.3)
    t, eta = random_phase_series(f, s, 200.0, 20.0, seed=7)
    assert t.shape == eta.shape == (4000,)
    assert t[1] - t[0] == pytest.approx(0.05)
    assert 4.0 * eta.std() == pytest.approx(20.0, rel=1e-3)  # exact variance on a periodic record
    _, eta2 = random_phase_series(f, s, 200.0, 20.0, seed=7)
    assert np.array_equal(eta, eta2)
    assert not np.allclose(eta, random_phase_series(f, s, 200.0, 20.0, seed=8)[1])
    fw, sw = welch_spectrum(eta, 20.0, segment_s=20.0)
    p, q = spectral_parameters(fw, sw), spectral_parameters(f, s)
    assert p.hm0_mm == pytest.approx(q.hm0_mm, rel=0.02)
    assert p.te_s == pytest.approx(q.te_s, rel=0.02)
    assert p.tm02_s == pytest.approx(q.tm02_s, rel=0.02)
    assert p.tp_s == pytest.approx(q.tp_s, rel=0.06)


def test_bad_spectra_are_refused() -> None:
    f = np.linspace(0, 10, 101)
    s = jonswap_spectrum(f, 10.0, 1.0)
    with pytest.raises(SpectrumError, match="Nyquist 4 Hz"):
        random_phase_series(f, s, 10.0, 8.0, seed=0)
    with pytest.raises(SpectrumError, match="increasing"):
        jonswap_spectrum(f[::-1], 10.0, 1.0)
    with pytest.raises(SpectrumError, match=r"tp -1\.0 s"):
        jonswap_spectrum(f, 10.0, -1.0)
    with pytest.raises(SpectrumError, match="no energy"):
        spectral_parameters(f, np.zeros_like(f))
    with pytest.raises(SpectrumError, match="NaN"):
        welch_spectrum(np.array([1.0, np.nan] * 20), 10.0)
