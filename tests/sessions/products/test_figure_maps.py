"""figures.amplitude_map: a matplotlib PNG whose colours follow the amplitude and leave NaN cells blank."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.image as mpimg
import numpy as np
from tankside.sessions.products import figures


def _cells(path: Path) -> tuple[int, int]:
    """(viridis colours each covering ≥ 1000 px — map cells, not the thin colour-bar rows; white pixels)."""
    img = (mpimg.imread(path)[..., :3] * 255).round().astype(np.int64)
    flat = img.reshape(-1, 3)
    lut = (matplotlib.colormaps["viridis"](np.linspace(0, 1, 256))[:, :3] * 255).round().astype(np.int64)
    code = flat @ np.array([1 << 16, 1 << 8, 1])
    colours, counts = np.unique(code, return_counts=True)
    in_lut = np.isin(colours, lut @ np.array([1 << 16, 1 << 8, 1]))
    return int(np.count_nonzero(in_lut & (counts >= 1000))), int(np.count_nonzero(code == 0xFFFFFF))


def test_amplitude_map_colours_follow_the_data(tmp_path: Path) -> None:
    x0, y0 = np.meshgrid(np.linspace(0.0, 1300.0, 14), np.linspace(-400.0, 400.0, 9))
    amp = 0.5 + x0 / 1300.0  # mm, rising along the flume
    full = figures.amplitude_map(x0, y0, amp, tmp_path / "amp.png", freq_hz=2.0)
    assert full.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    n_full, white_full = _cells(full)
    flat = figures.amplitude_map(x0, y0, np.ones_like(amp), tmp_path / "flat.png")
    n_flat, _ = _cells(flat)
    assert n_full >= 12 and n_flat == 1  # one colour per column of the rising map, one for a flat map
    holes = amp.copy()
    holes[:, :7] = np.nan
    half = figures.amplitude_map(x0, y0, holes, tmp_path / "half.png")
    n_half, white_half = _cells(half)
    assert 5 <= n_half <= 8
    assert white_half > white_full * 1.2  # the missing half is left blank
