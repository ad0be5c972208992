"""`tankside analyze / rao / spectrum / bench-analysis` end to end through the real Typer app."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from synthetic_runs import focused_gain, make_run, regular_wave
from tankside.pipeline.waves.spectra import jonswap_spectrum, random_phase_series
from tankside.server.cli import build_app
from typer.testing import CliRunner

K = 2 * np.pi / 350.0
runner = CliRunner()


def _cli(*args: str):  # type: ignore[no-untyped-def]
    return runner.invoke(build_app(), list(args))


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("cli")
    gain = focused_gain(800.0, 0.0, 1.4, 120.0)
    paths = {"without": d / "without.nc", "with": d / "with.nc", "small": d / "small.nc", "irr": d / "irr.nc"}
    make_run(regular_wave(2.0, 2.0, K, 0.1)).to_netcdf(paths["without"])
    make_run(regular_wave(2.0, 2.0, K, 0.1, gain=gain), seed=4).to_netcdf(paths["with"])
    make_run(regular_wave(2.0, 2.0, K), rows=9, cols=12, x_range=(3000.0, 3400.0)).to_netcdf(paths["small"])
    f = np.linspace(0, 10, 2001)
    s = jonswap_spectrum(f, 8.0, 0.8, gamma=3.3)
    _, series = random_phase_series(f, s, 60.0, 50.0, seed=2)
    ts = np.arange(series.size) / 50.0

    def irregular(x, y, t):  # type: ignore[no-untyped-def]
        return np.interp(t - x / 1000.0, ts, series) * (t > 1.0)

    make_run(irregular, rows=4, cols=5, fps=50.0, duration_s=40.0, noise_mm=0.0, nan_fraction=0.0).to_netcdf(
        paths["irr"]
    )
    return paths


def test_help_works_for_every_command() -> None:
    for cmd in ("analyze", "rao", "spectrum", "bench-analysis"):
        r = _cli(cmd, "--help")
        assert r.exit_code == 0, r.output
        assert "Usage" in r.output


def test_analyze_writes_products(runs: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "p.nc"
    r = _cli("analyze", str(runs["without"]), "--freq", "2", "--window", "1.5:5", "--out", str(out))
    assert r.exit_code == 0, r.output
    with xr.open_dataset(out) as ds:
        assert float(np.nanmedian(ds["amplitude"])) == pytest.approx(2.0, rel=0.01)
        assert ds.attrs["freq_hz"] == 2.0 and ds.attrs["window_s"] == "1.5:5"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--freq", "75"], "at or above the Nyquist frequency 50 Hz"),
        (["--freq", "2", "--window", "4:9"], "window 4:9 s lies outside the record 0:4.99 s"),
        (["--freq", "2", "--window", "abc"], "must read t0:t1"),
        (["--freq", "2", "--still-frames", "300"], "no still frames"),
        (["--freq", "2", "--flume-length", "1400", "--depth", "50"], "reflection-free window"),
    ],
)
def test_analyze_bad_input_exits_nonzero_without_output(
    runs: dict[str, Path], tmp_path: Path, args: list[str], message: str
) -> None:
    out = tmp_path / "p.nc"
    r = _cli("analyze", str(runs["without"]), "--out", str(out), *args)
    assert r.exit_code == 2
    assert message in r.output
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_rao_with_png(runs: dict[str, Path], tmp_path: Path) -> None:
    out, png = tmp_path / "rao.nc", tmp_path / "rao.png"
    r = _cli(
        "rao",
        str(runs["with"]),
        str(runs["without"]),
        "--freq",
        "2",
        "--window",
        "1.5:5",
        "--out",
        str(out),
        "--png",
        str(png),
        "--outline",
        "750,-50;850,-50;850,50;750,50",
    )
    assert r.exit_code == 0, r.output
    with xr.open_dataset(out) as ds:
        assert float(np.nanmax(ds["rao"])) == pytest.approx(1.4, rel=0.02)
        assert set(ds.data_vars) >= {"rao", "phase_shift", "x0", "y0", "amplitude_with", "amplitude_without"}
    assert png.stat().st_size > 1000


def test_rao_unmatched_grids_refused(runs: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "rao.nc"
    r = _cli("rao", str(runs["with"]), str(runs["small"]), "--freq", "2", "--window", "1.5:4.5", "--out", str(out))
    assert r.exit_code == 2 and "grids cannot be matched" in r.output
    assert not out.exists()


def test_spectrum_json_of_irregular_run(runs: dict[str, Path]) -> None:
    r = _cli("spectrum", str(runs["irr"]), "--node", "2,3", "--json", "--window", "2:40", "--segment", "8")
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    assert res["hm0_mm"] == pytest.approx(8.0, rel=0.1)
    assert res["tp_s"] == pytest.approx(0.8, rel=0.12)
    assert len(res["frequency_hz"]) == len(res["density_mm2_hz"]) > 10
    assert {"te_s", "tm02_s"} <= set(res)
    m = _cli("spectrum", str(runs["irr"]), "--mean", "--window", "2:40")
    assert m.exit_code == 0 and "Hm0" in m.output
    bad = _cli("spectrum", str(runs["irr"]), "--node", "9,9")
    assert bad.exit_code == 2 and "outside the 4x5 grid" in bad.output


def test_bench_analysis_json() -> None:
    r = _cli("bench-analysis", "--json", "--repeats", "1")
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    assert res["frames"] == 500 and res["grid"] == "27x50" and res["best_s"] > 0
