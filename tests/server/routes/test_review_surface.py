"""GET /api/runs/{id}/surface: a run's reconstructed surface for the Review page's playback, decimated in time
and space, the same numbers as the run's surface.nc."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import xarray as xr
from fastapi.testclient import TestClient
from station_helpers import login
from surface_runs import MISSING, wave_surface_run
from tankside.server.archive_access import open_archive
from tankside.sessions.archive import run_files as rf


def test_the_surface_is_served_for_playback(app_factory: Callable[..., TestClient]) -> None:
    c = app_factory()
    login(c, "supervisor")  # reading only: any signed-in user
    a = open_archive(c.app, c.app.state.station)  # type: ignore[attr-defined]
    row = wave_surface_run(a, frames=40, rows=9, cols=21, amp_mm=1.0)
    with xr.open_dataset(a.run_dir(row) / rf.SURFACE) as ds:
        z, t, x, y = ds["z"].values, ds["time"].values, ds["x"].values, ds["y"].values

    r = c.get(f"/api/runs/{row.id}/surface")
    assert r.status_code == 200, r.text
    s = r.json()
    assert s["frames_total"] == 40 and s["frame_step"] == 1 and s["node_step"] == 1 and s["shape"] == [40, 9, 21]
    got = np.array(s["eta_mm"], dtype=float)  # None → nan
    assert got.shape == (40, 9, 21) and np.isnan(got[:, MISSING[0], MISSING[1]]).all()
    assert np.array_equal(np.isnan(got), np.isnan(z)) and np.nanmax(np.abs(got - z)) <= 0.0005
    assert np.allclose(s["times_s"], t, atol=1e-4) and s["times_s"][1] == 0.05
    assert np.allclose(s["x_mm"], np.nanmean(x, axis=(0, 1)), atol=0.01) and s["x_mm"][0] == -150.0
    assert np.allclose(s["y_mm"], np.nanmean(y, axis=(0, 2)), atol=0.01) and s["y_mm"][-1] == 80.0
    assert 0.95 <= s["limit_mm"] <= 1.0  # 99.5th percentile of |η| for a 1 mm wave

    r = c.get(f"/api/runs/{row.id}/surface", params={"max_frames": 8, "max_cells": 50})
    s = r.json()
    k = s["node_step"]
    assert s["frame_step"] == 5 and len(s["times_s"]) == 8 and k == 3 and s["shape"] == [8, 3, 7], s["shape"]
    got = np.array(s["eta_mm"], dtype=float)
    assert np.nanmax(np.abs(got - z[::5, ::3, ::3])) <= 0.0005 and np.allclose(s["times_s"], t[::5], atol=1e-4)

    assert c.get(f"/api/runs/{row.id}/surface", params={"max_frames": 1}).status_code == 422
    assert c.get("/api/runs/999/surface").status_code == 404
    (a.run_dir(row) / rf.SURFACE).unlink()
    r = c.get(f"/api/runs/{row.id}/surface")
    assert r.status_code == 404 and "no reconstructed surface" in r.json()["detail"], r.text


def test_reading_the_surface_needs_a_signed_in_user(app_factory: Callable[..., TestClient]) -> None:
    c = app_factory()
    a = open_archive(c.app, c.app.state.station)  # type: ignore[attr-defined]
    row = wave_surface_run(a, frames=4)
    assert c.get(f"/api/runs/{row.id}/surface").status_code == 401
