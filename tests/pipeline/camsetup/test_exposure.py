"""Histogram, saturation and the suggested exposure on synthetic frames."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.camsetup.exposure import ExposureError, histogram, saturated_fraction, suggest_exposure


def test_histogram_counts_every_pixel_in_its_bin() -> None:
    img = np.array([[0, 1, 255], [128, 128, 64]], dtype=np.uint8)
    h = histogram(img, bins=4)
    assert h.tolist() == [2, 1, 2, 1]
    img12 = np.array([[0, 4095, 2048]], dtype=np.uint16)
    assert histogram(img12, bins=2).tolist() == [1, 2]


def test_saturation_fraction() -> None:
    img = np.zeros((10, 10), np.uint8)
    img[0, :5] = 255
    assert saturated_fraction(img) == pytest.approx(0.05)
    assert saturated_fraction(np.full((4, 4), 4095, np.uint16)) == 1.0


def test_suggestion_scales_linearly_to_the_target() -> None:
    rng = np.random.default_rng(0)
    img = rng.uniform(0, 100, (100, 100)).astype(np.uint8)  # 99.5th percentile ≈ 99 DN
    a = suggest_exposure(img, 2000.0, target=0.8)
    assert a.warning == "" and a.saturated == 0
    level = np.percentile(img, 99.5) / 255
    assert a.suggested_us == pytest.approx(2000 * 0.8 / level, rel=1e-6)


def test_saturated_frames_get_at_most_half_and_a_warning() -> None:
    img = np.full((50, 50), 255, np.uint8)
    a = suggest_exposure(img, 8000.0)
    assert a.suggested_us <= 4000.0 and "saturated" in a.warning
    assert suggest_exposure(img, 8000.0, min_us=5000.0).suggested_us == 5000.0
    with pytest.raises(ExposureError, match="target level"):
        suggest_exposure(img, 100.0, target=1.5)
