"""sessions/wec/figures.py directly: each report figure drawn from real analysis results (compare_traces,
free_decay, rao_table, power_summary), written atomically as PNG or SVG; the SVGs keep their text
(``svg.fonttype = none``), so the titles and legends are checked for the numbers of the analysis.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import cv2
import matplotlib
import numpy as np
import pytest
from tankside.pipeline.wec.analysis import free_decay
from tankside.pipeline.wec.motion_compare import compare_traces
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.figures import comparison_figure, decay_figure, power_figure, rao_curves
from tankside.sessions.wec.power import power_summary
from tankside.sessions.wec.rao import RaoTest, rao_table
from tankside.sessions.wec.traces import Trace

T = np.arange(0, 10.0, 0.01)


@pytest.fixture(autouse=True)
def svg_text() -> Iterator[None]:
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        yield


def texts(svg: Path) -> str:
    """Every text element of an SVG, joined by newlines."""
    return "\n".join("".join(e.itertext()) for e in ET.parse(svg).iter("{http://www.w3.org/2000/svg}text"))


def no_temporaries(folder: Path) -> bool:
    return not [p for p in folder.iterdir() if p.name.startswith(".")]


def test_comparison_figure_shows_the_lag_and_both_traces(tmp_path: Path) -> None:
    q = 4.0 * np.sin(2 * np.pi * 0.8 * T)
    s = 4.0 * np.sin(2 * np.pi * 0.8 * (T - 0.05)) + 0.02  # the stereo trace 50 ms late, 0.02° off
    res = compare_traces(T, q, T, s)
    assert res.lag_s == pytest.approx(0.05, abs=2e-3)
    out = comparison_figure(res, tmp_path / "cmp.svg", "deg", "QTM pitch", "Tankside pitch")
    words = texts(out)
    assert f"lag {res.lag_s:.4f} s" in words
    assert "reference: QTM pitch" in words and "stereo: Tankside pitch" in words
    assert f"RMSE {res.rmse:.4g} deg (eq. 4.7), {res.n_samples} samples" in words
    assert f"mean {res.mean_percent_difference:.3f} %" in words
    png = comparison_figure(res, tmp_path / "cmp.png", "deg", "QTM", "Tankside")
    img = cv2.imread(str(png))
    assert img is not None and 800 < img.shape[0] < img.shape[1]  # 8 × 7.5 in at 120 dpi, cropped tight
    red = np.all(np.abs(img.astype(int) - (40, 40, 198)) < 30, axis=2)  # the reference line (#c62828, BGR)
    assert red.sum() > 500
    assert no_temporaries(tmp_path)


def test_decay_figure_marks_the_extrema_the_decrement_used(tmp_path: Path) -> None:
    wn, zeta = 2 * np.pi * 1.2, 0.05
    x = 8.0 * np.exp(-zeta * wn * T) * np.cos(wn * np.sqrt(1 - zeta**2) * T)
    res = free_decay(T, x)
    assert res.damping_ratio == pytest.approx(zeta, rel=0.05)
    words = texts(decay_figure(T, x, res, tmp_path / "decay.svg", "pitch (deg)"))
    assert f"ζ {res.damping_ratio:.4f}, f_n {res.natural_frequency_hz:.4f} Hz" in words
    assert f"extrema used ({res.peaks_used})" in words and "pitch (deg)" in words


def _rao_test(freq: float, config: str, amp_deg: float) -> RaoTest:
    return RaoTest(
        f"{config}-{freq}",
        Trace(T, amp_deg * np.sin(2 * np.pi * freq * T + 0.3), "deg", "pitch"),
        Trace(T, 5.0 * np.sin(2 * np.pi * freq * T), "mm", "P1"),
        freq,
        config,
    )


def test_rao_curves_draw_one_curve_per_configuration(tmp_path: Path) -> None:
    rows = rao_table([_rao_test(f, c, a) for c, a in (("", 2.0), ("PTO 2", 1.0)) for f in (0.8, 1.0, 1.4)])
    words = texts(rao_curves(rows, tmp_path / "rao.svg"))
    assert "tests" in words and "PTO 2" in words  # the unnamed configuration is called "tests"
    assert "wave period (s), full scale 1:10" in words and "RAO (deg/m)" in words
    lines = words.splitlines()
    # each panel's legend names each configuration once: one curve per configuration, not one per test
    assert lines.count("tests") == 2 and lines.count("PTO 2") == 2


def test_power_figure_states_the_mean_at_both_scales(tmp_path: Path) -> None:
    theta = 3.0 * np.sin(2 * np.pi * 1.0 * T)
    summary, t, p = power_summary(Trace(T, theta, "deg", "pitch"), damping=0.2, scale=10.0, window=(2.0, 8.0))
    words = texts(power_figure(t, p, summary, tmp_path / "power.svg"))
    assert f"mean {summary['mean_power_w']:.4g} W" in words
    assert f"pitch: full scale 1:10 mean {summary['mean_power_full_w']:.4g} W" in words
    assert summary["mean_power_w"] > 0


def test_a_figure_must_be_png_or_svg(tmp_path: Path) -> None:
    res = compare_traces(T, np.sin(T), T, np.sin(T))
    with pytest.raises(ProductError, match=r"must end in \.png or \.svg"):
        comparison_figure(res, tmp_path / "cmp.jpg", "deg", "a", "b")
    assert list(tmp_path.iterdir()) == []
