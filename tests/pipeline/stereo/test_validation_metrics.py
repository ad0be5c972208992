"""Still-water flatness metrics (eq. 2.42, 2.43) and known-profile deviations."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.stereo.validation_metrics import (
    gaussian_curvature,
    mean_gaussian_curvature,
    profile_deviation,
    relative_error,
    rms_roughness,
)


def test_roughness_of_a_known_field() -> None:
    z = np.array([[1.0, -1.0], [1.0, -1.0]])
    assert rms_roughness(z + 7.0) == pytest.approx(1.0)
    assert rms_roughness(np.array([[np.nan, 2.0], [4.0, np.nan]])) == pytest.approx(1.0)
    with pytest.raises(AnalysisError):
        rms_roughness(np.full((2, 2), np.nan))


def test_gaussian_curvature_of_a_sphere_cap_and_a_plane() -> None:
    x, y = np.meshgrid(np.linspace(-40, 40, 81), np.linspace(-30, 30, 61))
    r = 500.0
    z = np.sqrt(r**2 - x**2 - y**2)
    k = gaussian_curvature(x, y, z)
    assert np.nanmedian(k[5:-5, 5:-5]) == pytest.approx(1 / r**2, rel=1e-3)
    assert mean_gaussian_curvature(x, y, 0.01 * x - 0.02 * y + 3) == pytest.approx(0.0, abs=1e-15)


def test_relative_error_and_profile_deviation() -> None:
    assert relative_error(np.array([0.4]), 0.0, 2000.0)[0] == pytest.approx(2e-4)
    truth = np.zeros((4, 3))
    meas = truth + np.array([[3.0, 4.0, 0.5], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [np.nan, 0, 0]])
    d = profile_deviation(meas, truth)
    assert d.max_xy_mm == pytest.approx(5.0) and d.max_z_mm == pytest.approx(1.0)
    assert d.rms_xy_mm == pytest.approx(np.sqrt(25 / 3)) and d.rms_z_mm == pytest.approx(np.sqrt(1.25 / 3))
    assert d.n_points == 3
    with pytest.raises(AnalysisError, match="camera distance"):
        relative_error(np.zeros(1), 0.0, 0.0)
