"""Elevation from reconstructed points: tilted still plane, drift correction, smoothing, errors."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_runs import make_run, regular_wave
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.stereo.elevation import compute_elevation, gaussian_smooth, xtz_slice

K = 2 * np.pi / 350.0


def _arrays(ds):  # type: ignore[no-untyped-def]
    return ds.x.values, ds.y.values, ds.z.values, ds.time.values


def test_still_plane_with_tilt_and_offset_is_recovered() -> None:
    ds = make_run(regular_wave(3.0, 2.0, K), plane=(0.004, -0.002, 5.0), noise_mm=0.02, nan_fraction=0.0)
    el = compute_elevation(*_arrays(ds))
    a, b, c = el.plane
    assert a == pytest.approx(0.004, abs=2e-6) and b == pytest.approx(-0.002, abs=2e-6)
    assert c == pytest.approx(5.0, abs=0.01)
    assert np.nanstd(el.eta[:50]) < 0.03  # still frames are flat after the reference
    assert el.x0[0, 0] == pytest.approx(100.0, abs=0.5) and el.y0[-1, 0] == pytest.approx(150.0, abs=0.5)
    assert "0.004" in str(el.attrs["reference"])


def test_eta_at_mean_position_with_drift_matches_analytic() -> None:
    fn = regular_wave(3.0, 2.0, K)
    ds = make_run(fn, drift=(0.3, 0.1), noise_mm=0.0, nan_fraction=0.0)
    el = compute_elevation(*_arrays(ds), detrend="none")
    truth = fn(el.x0[None], el.y0[None], ds.time.values[:, None, None])
    err_corr = np.nanmax(np.abs(el.eta - truth)[:, 2:-2, 2:-2])
    raw = compute_elevation(*_arrays(ds), detrend="none", drift_correction=False)
    err_raw = np.nanmax(np.abs(raw.eta - truth)[:, 2:-2, 2:-2])
    assert err_corr < 0.5 * err_raw  # the first-order correction removes most of the drift error
    assert err_corr < 0.05  # mm, for 3 mm waves drifting 0.9 mm


def test_nan_nodes_stay_nan_and_are_not_marked_measured() -> None:
    ds = make_run(regular_wave(2.0, 2.0, K), nan_fraction=0.05)
    el = compute_elevation(*_arrays(ds))
    assert np.array_equal(el.measured, np.isfinite(ds.z.values))
    assert np.all(np.isnan(el.eta[~el.measured]))


def test_no_still_frames_is_refused() -> None:
    ds = make_run(regular_wave(3.0, 2.0, K, t_on=0.0, rise=0.01))
    with pytest.raises(AnalysisError, match=r"no still frames: .* above the still tolerance 0.5 mm"):
        compute_elevation(*_arrays(ds))
    with pytest.raises(AnalysisError, match="still frames 900 outside the record of 500 frames"):
        compute_elevation(*_arrays(ds), still_frames=900)
    x, y, z, t = _arrays(ds)
    z = z.copy()
    z[:50] = np.nan
    with pytest.raises(AnalysisError, match="only 0 nodes measured"):
        compute_elevation(x, y, z, t)


def test_gaussian_smoothing_reduces_noise_and_states_kernel() -> None:
    ds = make_run(regular_wave(0.0, 2.0, K), noise_mm=0.2, nan_fraction=0.02)
    el = compute_elevation(*_arrays(ds), still_tolerance_mm=1.0, sigma_t_frames=2.0, sigma_xy_nodes=1.0)
    raw = compute_elevation(*_arrays(ds), still_tolerance_mm=1.0)
    assert np.nanstd(el.eta) < 0.4 * np.nanstd(raw.eta)
    assert "sigma 2 frames" in str(el.attrs["smoothing"]) and "1 nodes" in str(el.attrs["smoothing"])
    e = np.zeros((5, 3, 3))
    e[2, 1, 1] = np.nan
    assert np.isnan(gaussian_smooth(e, 1.0, 1.0)[2, 1, 1])


def test_xtz_slice_is_the_row_history() -> None:
    ds = make_run(regular_wave(3.0, 2.0, K))
    el = compute_elevation(*_arrays(ds))
    x, eta = xtz_slice(el.eta, el.x0, 13)
    assert x.shape == (50,) and eta.shape == (500, 50)
    assert np.array_equal(eta, el.eta[:, 13, :], equal_nan=True)
    with pytest.raises(AnalysisError, match="row 27 outside the grid of 27 rows"):
        xtz_slice(el.eta, el.x0, 27)
