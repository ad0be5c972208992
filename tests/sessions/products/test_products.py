"""Run reading against the contract, atomic product writes, product round trip, figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from synthetic_runs import focused_gain, make_run, regular_wave
from tankside.sessions.errors import ProductError
from tankside.sessions.products import figures
from tankside.sessions.products.datasets import atomic_write, read_product, read_run
from tankside.sessions.products.wave_analysis import analyze_run, rao_files

K = 2 * np.pi / 350.0


@pytest.fixture(scope="module")
def run_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("runs") / "run.nc"
    make_run(regular_wave(3.0, 2.0, K, 0.3), duration_s=3.0).to_netcdf(p)
    return p


def test_products_round_trip(run_file: Path, tmp_path: Path) -> None:
    run = read_run(run_file)
    assert run.grid == (27, 50) and run.fps == 100.0 and run.z.dtype == np.float64
    ds = analyze_run(run, 2.0, window=(1.5, 3.0))
    out = atomic_write(ds, tmp_path / "products.nc")
    back = read_product(out, ("eta", "amplitude", "phase", "fit_residual", "x0", "y0", "measured", "repaired"))
    assert back["eta"].dims == ("time", "row", "col") and back["amplitude"].dims == ("row", "col")
    assert back["eta"].attrs["units"] == "mm" and back["phase"].attrs["units"] == "rad"
    assert float(np.nanmedian(back["amplitude"])) == pytest.approx(3.0, rel=0.01)
    assert back.attrs["window_s"] == "1.5:3" and back.attrs["still_frames"] == 50
    assert "plane z =" in back.attrs["reference"] and back.attrs["smoothing"] == "none"
    assert np.array_equal(back["measured"].values.astype(bool), np.isfinite(run.z))
    assert [p.name for p in tmp_path.iterdir()] == ["products.nc"]  # no temporary left


def test_failed_write_leaves_nothing(run_file: Path, tmp_path: Path) -> None:
    ds = analyze_run(read_run(run_file), 2.0, window=(1.5, 3.0))
    ds.attrs["bad"] = {"not": "serialisable"}
    with pytest.raises(TypeError):
        atomic_write(ds, tmp_path / "p.nc")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ProductError, match="does not exist"):
        atomic_write(ds, tmp_path / "nope" / "p.nc")


def test_contract_violations_are_named(tmp_path: Path) -> None:
    ds = make_run(regular_wave(1.0, 2.0, K), duration_s=1.0, rows=5, cols=6)
    ds.attrs["grid"] = "27x50"
    ds.to_netcdf(tmp_path / "badgrid.nc")
    with pytest.raises(ProductError, match="grid attribute '27x50' does not match the data's 5x6"):
        read_run(tmp_path / "badgrid.nc")
    ds.drop_vars("z").to_netcdf(tmp_path / "noz.nc")
    with pytest.raises(ProductError, match="variable 'z' missing"):
        read_run(tmp_path / "noz.nc")
    with pytest.raises(ProductError, match="not found"):
        read_run(tmp_path / "absent.nc")
    (tmp_path / "junk.nc").write_text("not netcdf")
    with pytest.raises(ProductError, match="not readable NetCDF"):
        read_run(tmp_path / "junk.nc")


def test_rao_product_and_figures(tmp_path: Path) -> None:
    gain = focused_gain(700.0, 0.0, 1.5, 100.0)
    make_run(regular_wave(2.0, 2.0, K, gain=gain), duration_s=3.0).to_netcdf(tmp_path / "w.nc")
    make_run(regular_wave(2.0, 2.0, K), duration_s=3.0, seed=5).to_netcdf(tmp_path / "wo.nc")
    outline = np.array([[650.0, -50.0], [750.0, -50.0], [750.0, 50.0], [650.0, 50.0]])
    ds = rao_files(tmp_path / "w.nc", tmp_path / "wo.nc", 2.0, window=(1.5, 3.0), outline=outline)
    assert float(np.nanmax(ds["rao"])) == pytest.approx(1.5, rel=0.03)
    assert ds.attrs["structure_outline_mm"].startswith("650,-50;")
    png = figures.rao_figure(ds, tmp_path / "rao.png", outline=outline)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    svg = figures.phase_contours(
        ds["x0"].values,
        ds["y0"].values,
        np.angle(np.exp(1j * K * ds["x0"].values)),
        tmp_path / "phase.svg",
        outline=outline,
    )
    assert b"<svg" in svg.read_bytes()[:500]
    t = np.arange(10) / 10
    figures.xtz_figure(np.arange(5.0), t, np.ones((10, 5)), tmp_path / "xtz.png", row=3)
    figures.time_histories(t, {"node 1,2": np.sin(t)}, tmp_path / "th.png")
    figures.spectrum_figure(t, t**2, tmp_path / "sp.svg", reference=t)
    with pytest.raises(ProductError, match=r"must end in \.png or \.svg"):
        figures.time_histories(t, {"a": t}, tmp_path / "th.jpg")
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".nc")) == [
        "phase.svg",
        "rao.png",
        "sp.svg",
        "th.png",
        "xtz.png",
    ]
