"""What a recording started from the Record page gets by default (the page sends only what the operator set)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient
from station_helpers import PASSWORD, login, make_config
from tankside.server.app import create_app
from tankside.server.config import parse_config
from tankside.server.security.accounts import add_user


def _recorded(c: TestClient, body: dict[str, object]) -> dict[str, Any]:
    """Sign in as the technician, take control, record ``body`` through the API; the run once it is complete."""
    login(c, "technician")
    assert c.post("/api/control/take", json={}).status_code == 200
    r = c.post("/api/record", json=body)
    assert r.status_code == 202, r.text
    end = time.monotonic() + 120
    while c.get("/api/record").json()["running"] and time.monotonic() < end:
        time.sleep(0.05)
    run: dict[str, Any] = c.get(f"/api/runs/{r.json()['run_id']}").json()
    assert run["state"] == "complete", run
    return run


def test_a_page_started_run_prerenders_the_simulated_cameras(tmp_path: Path) -> None:
    """The simulated cameras cache still water (and one wave period) before the run instead of rendering every
    frame in the station while it records: a page-started run rendered every pair live (≈6 ms of CPU each) and fell
    minutes behind its trigger in a soak with busy CPUs."""
    app = create_app(make_config(tmp_path / "data"))
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    with TestClient(app) as c:
        run = _recorded(c, {"session": "D", "duration_s": 1.0, "fps": 20.0})  # as the page sends it
        meta = json.loads((tmp_path / "data" / run["directory"] / "run.json").read_text())
        assert meta["source"]["kind"] == "prerendered" and meta["source"]["still_frames"] >= 1, meta["source"]


def test_the_rig_files_sim_section_sets_what_the_simulated_cameras_record(tmp_path: Path) -> None:
    """``[sim]`` is the simulated cameras' image and grid (a soak records the thesis' 2048×1536 through it): a
    recording started through the API stores frames of that size and dots of that grid."""
    import zarr

    cfg = parse_config(
        {
            "station": {"data_dir": str(tmp_path / "data"), "viser": False},
            "sim": {"width_px": 400, "height_px": 300, "grid_rows": 7, "grid_cols": 11},
        },
        "test",
    )
    app = create_app(cfg)
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    with TestClient(app) as c:
        run = _recorded(c, {"session": "S", "duration_s": 1.0, "fps": 20.0, "mode": "dots"})
        raw = zarr.open_group(store=str(tmp_path / "data" / run["directory"] / "raw.zarr"), mode="r")
        assert raw["raw/cam0"].shape[1:] == (300, 400)
        assert raw["dots"].shape[2:4] == (7, 11)
