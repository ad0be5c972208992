"""One Wave-Surface RAO: the same pair of runs gives the same map through ``tankside rao``, the API and the
Review page's data (``GET /api/runs/{id}/maps`` is what the page draws; its figure is drawn from the same map)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import xarray as xr
from fastapi.testclient import TestClient
from synthetic_runs import focused_gain, make_run, regular_wave
from tankside.server.cli import build_app
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.index import Archive
from tankside.sessions.products.datasets import atomic_write, read_run
from tankside.sessions.products.wave_analysis import analyze_run
from typer.testing import CliRunner

K = 2 * np.pi / 350.0


def _archived_pair(a: Archive, cols_without: int) -> tuple[int, Path, Path]:
    """A structure run (focused gain 1.4 at x = 700 mm) and its reference run, both with PRODUCTS.nc."""
    session = a.get_or_create_session("RAO")
    ref = a.add_run(session.id, state="complete")
    run = a.add_run(session.id, state="complete", reference_run_id=ref.id)
    paths = []
    for row, cols, eta, seed in (
        (run, 20, regular_wave(2.0, 2.0, K, gain=focused_gain(700.0, 0.0, 1.4, 150.0)), 1),
        (ref, cols_without, regular_wave(2.0, 2.0, K), 2),
    ):
        d = a.run_dir(row)
        d.mkdir(parents=True, exist_ok=True)
        make_run(eta, rows=9, cols=cols, duration_s=3.0, seed=seed).to_netcdf(d / "run.nc")
        paths.append(atomic_write(analyze_run(read_run(d / "run.nc"), 2.0, window=(1.5, 3.0)), d / rf.PRODUCTS))
    return run.id, paths[0], paths[1]


def _cli_rao(with_p: Path, without_p: Path, out: Path) -> np.ndarray:
    r = CliRunner().invoke(build_app(), ["rao", str(with_p), str(without_p), "--freq", "2", "--out", str(out)])
    assert r.exit_code == 0, r.output
    with xr.open_dataset(out) as ds:
        return ds["rao"].values


def _page_rao(tech: TestClient, run_id: int) -> np.ndarray:
    rao = tech.get(f"/api/runs/{run_id}/maps").json()["rao"]
    assert rao is not None
    return np.array([[np.nan if v is None else v for v in row] for row in rao])


def test_same_pair_same_map_through_cli_api_and_page(
    client: TestClient, as_role: Callable[[str], TestClient], tmp_path: Path
) -> None:
    tech = as_role("technician")
    a: Archive = client.app.state.archive
    # the reference run's grid differs (fewer columns over the same span): tolerant node matching, not a ratio of
    # arrays that happen to have the same shape
    run_id, with_p, without_p = _archived_pair(a, cols_without=16)
    cli = _cli_rao(with_p, without_p, tmp_path / "RAO.nc")
    page = _page_rao(tech, run_id)
    assert cli.shape == page.shape == (9, 20)
    assert np.array_equal(np.isfinite(cli), np.isfinite(page))
    ok = np.isfinite(cli)
    assert ok.sum() > 100
    assert np.allclose(page[ok], cli[ok], atol=1e-4)  # the API rounds to 4 decimals
    assert float(np.nanmax(cli)) > 1.3 and 0.9 < float(np.nanmedian(cli)) < 1.1  # the focused gain, else ≈ 1
    png = tech.get(f"/api/runs/{run_id}/maps/rao.png")
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"


def test_grids_that_cannot_be_matched_give_no_map_and_say_why(
    client: TestClient, as_role: Callable[[str], TestClient]
) -> None:
    tech = as_role("technician")
    a: Archive = client.app.state.archive
    run_id, _w, without_p = _archived_pair(a, cols_without=20)
    with xr.open_dataset(without_p) as ds:
        moved = ds.load().assign(x0=ds["x0"] + 5000.0)  # the reference grid 5 m further down the flume
    atomic_write(moved, without_p)
    assert tech.get(f"/api/runs/{run_id}/maps").json()["rao"] is None
    png = tech.get(f"/api/runs/{run_id}/maps/rao.png")
    assert png.status_code == 404 and "grids cannot be matched" in png.json()["detail"]


def test_the_products_child_draws_every_review_map_the_route_then_serves(
    client: TestClient, as_role: Callable[[str], TestClient]
) -> None:
    """``run_products --reference`` (what the station runs after a recording) draws the amplitude, phase, XTZ and
    RAO maps into the run's cache under the route's own keys: the Review page's first view of each is that file."""
    from tankside.sessions.products.review_maps import premake_maps

    tech = as_role("technician")
    a: Archive = client.app.state.archive
    run_id, with_p, without_p = _archived_pair(a, cols_without=16)
    assert premake_maps(with_p.parent, with_p, without_p) == ["amplitude", "phase", "xtz", "rao"]
    premade = {p.name.split("-")[0]: p.read_bytes() for p in (with_p.parent / "maps").glob("*.png")}
    assert sorted(premade) == ["amplitude", "phase", "rao", "xtz"]
    for kind, png in premade.items():
        served = tech.get(f"/api/runs/{run_id}/maps/{kind}.png")
        assert served.status_code == 200 and served.content == png, kind
    assert premake_maps(without_p.parent, without_p) == ["amplitude", "phase", "xtz"]  # no reference: no RAO
