"""Focus metric (eq. 2.13) and Sobel focus peaking (eq. 2.14) on synthetic images."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest
from tankside.pipeline.camsetup.focus import FocusError, FocusHistory, focus_metric, peaking_overlay, sobel_magnitude


def step_edge(h: int = 40, w: int = 40, col: int = 20, lo: int = 10, hi: int = 110) -> np.ndarray:
    img = np.full((h, w), lo, dtype=np.uint8)
    img[:, col:] = hi
    return img


def test_sobel_of_a_step_is_four_times_the_step_on_the_two_edge_columns() -> None:
    e = sobel_magnitude(step_edge())
    assert np.allclose(e[:, 19], 400) and np.allclose(e[:, 20], 400)
    others = np.delete(e, [19, 20], axis=1)
    assert np.all(others == 0)


def test_peaking_paints_exactly_the_edge_pixels_red() -> None:
    img = step_edge()
    out = peaking_overlay(img, threshold=200.0)
    red = np.all(out == (0, 0, 255), axis=2)
    expected = np.zeros_like(red)
    expected[:, 19:21] = True
    assert np.array_equal(red, expected)
    grey = ~expected
    assert np.all(out[grey][:, 0] == img[grey]) and np.all(out[grey][:, 2] == img[grey])
    assert not np.any(np.all(peaking_overlay(img, threshold=400.5) == (0, 0, 255), axis=2))


def test_peaking_diagonal_edge_follows_the_edge() -> None:
    yy, xx = np.mgrid[0:64, 0:64]
    img = np.where(xx > yy, 200, 20).astype(np.uint8)
    red = np.all(peaking_overlay(img, threshold=300.0) == (0, 0, 255), axis=2)
    rows, cols = np.nonzero(red)
    assert len(rows) > 64
    inner = (rows > 1) & (rows < 62) & (cols > 1) & (cols < 62)  # borders are reflected
    assert np.max(np.abs(cols - rows)[inner]) <= 1  # only pixels next to the diagonal


def test_focus_metric_is_the_variance_of_the_laplacian() -> None:
    rng = np.random.default_rng(1)
    img = rng.integers(0, 255, (50, 60)).astype(np.uint8)
    lap = cv2.Laplacian(img.astype(np.float64), cv2.CV_64F, ksize=1)
    assert focus_metric(img) == pytest.approx(lap.var(), rel=1e-5)


def test_focus_metric_falls_with_blur_and_respects_roi() -> None:
    rng = np.random.default_rng(2)
    img = np.zeros((200, 300), np.float32)
    img[rng.integers(5, 195, 300), rng.integers(5, 295, 300)] = 255
    values = [focus_metric(cv2.GaussianBlur(img, (0, 0), s)) for s in (0.7, 1.0, 1.5, 2.5, 4.0)]
    assert all(a > b for a, b in itertools.pairwise(values))
    half = img.copy()
    half[:, 150:] = 0
    assert focus_metric(half, roi=(150, 0, 150, 200)) == 0.0
    assert focus_metric(half, roi=(0, 0, 150, 200)) > 0
    d2 = [focus_metric(cv2.GaussianBlur(img, (0, 0), s), downsample=2) for s in (1.0, 2.5, 5.0)]
    assert d2[0] > d2[1] > d2[2]


def test_bad_roi_and_shape_are_refused() -> None:
    with pytest.raises(FocusError, match="does not fit"):
        focus_metric(np.zeros((10, 10)), roi=(5, 5, 10, 10))
    with pytest.raises(FocusError, match="2-D"):
        focus_metric(np.zeros((4, 4, 3)))


def test_history_keeps_best_and_size() -> None:
    h = FocusHistory(size=3)
    for i, v in enumerate([5.0, 9.0, 1.0, 2.0, 3.0]):
        h.add(float(i), v)
    assert h.best == 9.0 and [v for _, v in h.values] == [1.0, 2.0, 3.0]


def test_peaking_overlay_paints_exactly_the_peaking_mask() -> None:
    from tankside.pipeline.camsetup.focus import peaking_mask

    rng = np.random.default_rng(3)
    img = cv2.GaussianBlur((rng.random((96, 128)) * 255).astype(np.uint8), (0, 0), 1.5)
    for thr in (5.5, 40.25, 123.4):
        out = peaking_overlay(img, thr, color_bgr=(10, 200, 255))
        mask = peaking_mask(img, thr)
        assert 0 < mask.sum() < mask.size
        assert np.array_equal(out[mask], np.tile(np.array([10, 200, 255], np.uint8), (int(mask.sum()), 1)))
        assert np.array_equal(out[~mask], np.repeat(img[~mask][:, None], 3, axis=1))
