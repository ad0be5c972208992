"""figures.rao_figure: a uniform RAO of 1 gets a readable colour bar (was ``1e-14+1``), a varying one its range."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from tankside.sessions.products import figures


def _bar(rao: np.ndarray) -> tuple[list[str], str, str]:
    x0, y0 = np.meshgrid(np.linspace(0.0, 300.0, 14), np.linspace(-100.0, 100.0, 9))
    ds = xr.Dataset(
        {"rao": (("row", "col"), rao), "x0": (("row", "col"), x0), "y0": (("row", "col"), y0)}, attrs={"freq_hz": 1.7}
    )
    fig = figures.rao_plot(ds)
    FigureCanvasAgg(fig).draw()
    cax = fig.axes[1]
    return (
        [t.get_text() for t in cax.get_yticklabels() if t.get_text()],
        cax.yaxis.get_offset_text().get_text(),
        fig.axes[0].get_title(),
    )


def test_a_uniform_rao_of_one_reads_one(tmp_path: Path) -> None:
    labels, offset, title = _bar(np.ones((9, 14)) + 1e-15 * np.random.default_rng(0).standard_normal((9, 14)))
    assert offset == "", offset  # no "1e-14+1"
    values = [float(t.replace("−", "-")) for t in labels]
    assert values and min(values) >= 0.94 and max(values) <= 1.06 and 1.0 in values, labels
    assert "uniform: 1 everywhere" in title, title
    out = figures.rao_figure(
        xr.Dataset(
            {
                "rao": (("row", "col"), np.ones((9, 14))),
                "x0": (("row", "col"), np.zeros((9, 14)) + np.arange(14)),
                "y0": (("row", "col"), np.zeros((9, 14)) + np.arange(9)[:, None]),
            }
        ),
        tmp_path / "rao.png",
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_varying_rao_keeps_its_range() -> None:
    x = np.linspace(0.5, 1.5, 14)
    labels, offset, title = _bar(np.tile(x, (9, 1)))
    values = [float(t.replace("−", "-")) for t in labels]
    assert offset == "" and min(values) >= 0.5 - 1e-9 and max(values) <= 1.5 + 1e-9 and len(values) >= 3, labels
    assert "uniform" not in title
    assert np.allclose(figures.colour_levels(np.tile(x, (9, 1)))[[0, -1]], [0.5, 1.5])
