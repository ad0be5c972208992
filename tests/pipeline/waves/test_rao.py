"""Wave-Surface RAO (eq. 3.2) on a focused gain field, same and moved grids, unmatched grids."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_runs import focused_gain, make_run, regular_wave
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.stereo.elevation import compute_elevation
from tankside.pipeline.waves.harmonic import harmonic_fit
from tankside.pipeline.waves.rao import rao_map

K = 2 * np.pi / 350.0
GAIN = focused_gain(800.0, 20.0, 1.6, 120.0)


def _fit(ds):  # type: ignore[no-untyped-def]
    el = compute_elevation(ds.x.values, ds.y.values, ds.z.values, ds.time.values)
    f = harmonic_fit(el.eta, ds.time.values, 2.0, (1.5, 5.0))
    return f.amplitude, f.phase, el.x0, el.y0


@pytest.mark.parametrize("offset", [(0.0, 0.0), (7.0, -4.0)])
def test_rao_of_focused_gain_field_within_2_percent(offset: tuple[float, float]) -> None:
    with_run = make_run(regular_wave(2.0, 2.0, K, 0.2, gain=GAIN), grid_offset=offset, noise_mm=0.03, seed=1)
    without = make_run(regular_wave(2.0, 2.0, K, 0.2), noise_mm=0.03, seed=2)
    out = rao_map(*_fit(with_run), *_fit(without))
    truth = GAIN(out["x0"], out["y0"], np.zeros(1))
    ok = np.isfinite(out["rao"])
    assert ok.mean() > 0.9
    assert np.nanmax(np.abs(out["rao"] / truth - 1.0)) < 0.02
    assert np.nanmax(np.abs(out["phase_shift"])) < 0.03
    assert bool(out["interpolated"].any()) == (offset != (0.0, 0.0))
    peak = np.unravel_index(np.nanargmax(out["rao"]), out["rao"].shape)
    assert abs(out["x0"][peak] - 800.0) < 30 and abs(out["y0"][peak] - 20.0) < 15


def test_phase_shift_of_a_slower_region() -> None:

    with_run = make_run(regular_wave(2.0, 2.0, K, 0.5), noise_mm=0.02)
    without = make_run(regular_wave(2.0, 2.0, K, 0.2), noise_mm=0.02)
    out = rao_map(*_fit(with_run), *_fit(without))
    assert np.nanmedian(out["phase_shift"]) == pytest.approx(0.3, abs=0.01)
    assert np.nanmedian(out["rao"]) == pytest.approx(1.0, abs=0.01)


def test_grids_that_cannot_be_matched_are_refused() -> None:
    a = make_run(regular_wave(2.0, 2.0, K), duration_s=2.0)
    b = make_run(regular_wave(2.0, 2.0, K), duration_s=2.0, rows=10, cols=20, x_range=(2000.0, 2500.0))
    fa, fb = _fit_short(a), _fit_short(b)
    with pytest.raises(AnalysisError, match=r"grids cannot be matched: 27x50 with-grid and 10x20 without-grid"):
        rao_map(*fa, *fb)


def _fit_short(ds):  # type: ignore[no-untyped-def]
    el = compute_elevation(ds.x.values, ds.y.values, ds.z.values, ds.time.values)
    f = harmonic_fit(el.eta, ds.time.values, 2.0, (1.0, 2.0))
    return f.amplitude, f.phase, el.x0, el.y0
