"""What a recording started from the Record page gets by default (the page sends only what the operator set)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from fastapi.testclient import TestClient
from station_helpers import PASSWORD, login, make_config
from tankside.server.app import create_app
from tankside.server.config import parse_config
from tankside.server.security.accounts import add_user


def test_a_page_started_run_prerenders_the_simulated_cameras(tmp_path: Path) -> None:
    """The simulated cameras cache still water (and one wave period) before the run instead of rendering every
    frame in the station while it records: a page-started run rendered every pair live (≈6 ms of CPU each) and fell
    minutes behind its trigger in a soak with busy CPUs."""
    app = create_app(make_config(tmp_path / "data"))
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    with TestClient(app) as c:
        login(c, "technician")
        assert c.post("/api/control/take", json={}).status_code == 200
        r = c.post("/api/record", json={"session": "D", "duration_s": 1.0, "fps": 20.0})  # as the page sends it
        assert r.status_code == 202, r.text
        run_id = r.json()["run_id"]
        end = time.monotonic() + 120
        while c.get("/api/record").json()["running"] and time.monotonic() < end:
            time.sleep(0.05)
        run = c.get(f"/api/runs/{run_id}").json()
        assert run["state"] == "complete", run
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
        login(c, "technician")
        assert c.post("/api/control/take", json={}).status_code == 200
        r = c.post("/api/record", json={"session": "S", "duration_s": 1.0, "fps": 20.0, "mode": "dots"})
        assert r.status_code == 202, r.text
        run_id = r.json()["run_id"]
        end = time.monotonic() + 120
        while c.get("/api/record").json()["running"] and time.monotonic() < end:
            time.sleep(0.05)
        run = c.get(f"/api/runs/{run_id}").json()
        assert run["state"] == "complete", run
        raw = zarr.open_group(store=str(tmp_path / "data" / run["directory"] / "raw.zarr"), mode="r")
        assert raw["raw/cam0"].shape[1:] == (300, 400)
        assert raw["dots"].shape[2:4] == (7, 11)
