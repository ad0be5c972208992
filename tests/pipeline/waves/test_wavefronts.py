"""Crest arrival and celerity recovered on a wave front of known celerity."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_runs import make_run, smooth_on
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.stereo.elevation import compute_elevation
from tankside.pipeline.waves.dispersion import phase_celerity
from tankside.pipeline.waves.harmonic import harmonic_fit
from tankside.pipeline.waves.wavefronts import (
    celerity_from_arrival,
    celerity_from_phase,
    crest_arrival,
    linear_celerity,
)

C = 600.0  # mm/s
F = 2.0


def _front(x, y, t):  # type: ignore[no-untyped-def]
    tau = t - 0.6 - x / C
    return 2.0 * np.sin(2 * np.pi * F * tau) * smooth_on(tau, 0.0, 0.25) * (tau > 0)


def test_crest_arrival_and_celerity_of_a_known_front() -> None:
    ds = make_run(_front, duration_s=4.0, x_range=(50.0, 800.0), noise_mm=0.02, nan_fraction=0.0)
    el = compute_elevation(ds.x.values, ds.y.values, ds.z.values, ds.time.values)
    arr = crest_arrival(el.eta, ds.time.values)
    # first crest after the smooth onset: tau where the ramped sine peaks, same for every node
    tau = np.linspace(0, 0.5, 50001)
    tau_c = tau[np.argmax(np.sin(2 * np.pi * F * tau) * smooth_on(tau, 0.0, 0.25))]
    expected = 0.6 + el.x0 / C + tau_c
    assert np.nanmax(np.abs(arr - expected)) < 0.01  # s: every node within one frame
    assert np.nanmedian(np.abs(arr - expected)) < 0.003
    cel = celerity_from_arrival(el.x0, arr)
    assert np.nanmedian(cel) == pytest.approx(C, rel=0.01)
    fit = harmonic_fit(el.eta, ds.time.values, F, (2.4, 4.0))
    cp = celerity_from_phase(el.x0, fit.phase, F)
    assert np.nanmedian(cp) == pytest.approx(C, rel=0.01)
    with pytest.raises(AnalysisError, match="span 2 columns"):
        celerity_from_arrival(el.x0, arr, span=2)


def test_linear_celerity_for_depth() -> None:
    c = linear_celerity(np.array([20.0, 50.0]), 2.0)
    assert c["dispersion"][1] == pytest.approx(float(phase_celerity(2.0, 50.0)))
    assert np.all(c["dispersion"] < c["shallow"])  # dispersion slows 2 Hz waves at these depths
